"""The LittleDog MuJoCo model: an ``MjSpec`` builder, the heightfield filler and a thin simulator.

Physics and terrain are kept apart (as in dm_control's quadruped): ``build_model`` makes a robot
over an empty heightfield sized for a board, and the pure function ``heightfield_data`` turns a
``Board`` into the normalised elevation array that ``LittleDogSim.set_board`` copies into
``model.hfield_data`` (and re-uploads to a GPU render context through ``mjr_uploadHField``).
Geometry and masses come from ``hal_envs.quadruped.robot`` (legs from its ``kinematics``) so that
planner, controller and simulator share one robot (trunk 1.8 kg, total 2.72 kg, the URDF's). Contacts are only robot-vs-terrain
(no leg-leg or trunk-leg pairs), and the contact softness is tuned so that the 1 cm foot spheres
sink less than a millimetre into the heightfield (checked in ``tests/test_littledog.py``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional, Protocol

import mujoco
import numpy as np

from hal_envs.quadruped import kinematics as K
from hal_envs.quadruped import robot as R

__all__ = [
    "BoardLike",
    "TIMESTEP",
    "MAX_TERRAIN_HEIGHT",
    "JOINT_NAMES",
    "build_spec",
    "build_model",
    "heightfield_data",
    "LittleDogSim",
]


class BoardLike(Protocol):
    """The fields of ``hal_envs.quadruped.terrain.Board`` this module reads."""

    name: str
    heights: np.ndarray  # (nx, ny) metres; heights[ix, iy] at x = ix*res, y = iy*res - width/2
    resolution: float
    start_x: float
    goal_x: float

    @property
    def width(self) -> float: ...


# --- simulation knobs ---------------------------------------------------------------------
TIMESTEP = 0.004  # 4 ms: stable with the stiff contacts, feet sink < 0.03 mm, and ~170x real time
SOLVER_ITERATIONS = 8  # Newton converges in a few iterations on this small contact set
LS_ITERATIONS = 6  # line-search iterations per Newton step
FOOT_SOLREF = (2 * TIMESTEP, 1.0)  # contact time constant = 2 timesteps (the stiffest MuJoCo allows), critically damped
FOOT_SOLIMP = (0.9, 0.95, 0.001, 0.5, 2.0)  # MuJoCo default: stiffer impedance made the 4-foot stance chatter (slips)
FOOT_FRICTION = (1.0, 0.005, 0.0001)  # rubber feet on wood/rock boards
LEG_FRICTION = (0.6, 0.005, 0.0001)  # shank/thigh plastic sliding over obstacle edges
MAX_TERRAIN_HEIGHT = 0.12  # elevation scale of the heightfield (boards are in [0, 0.12] m)
HFIELD_BASE = 0.05  # heightfield slab thickness below z = 0 (m)

# --- robot knobs --------------------------------------------------------------------------
TRUNK_MASS = R.TRUNK_MASS
TRUNK_HALF_SIZE = R.TRUNK.half_size  # box half extents (m), robot.TRUNK
HIP_MASS, THIGH_MASS, SHANK_MASS, LEG_RADIUS = R.HIP_MASS, R.THIGH_MASS, R.SHANK_MASS, R.LEG_RADIUS
JOINT_ARMATURE = 0.003  # reflected rotor inertia of the geared servos (kg m^2)
JOINT_DAMPING = 0.05  # passive joint damping (N m s / rad)
SERVO_KP = 50.0  # position gain (N m / rad): ~1 mm foot sag; softer servos let the trunk drift out of the support triangle
SERVO_KV = 1.5  # velocity gain (N m s / rad): damps the foot chatter of the stiff contacts
SERVO_TORQUE = 4.0  # torque limit (N m), generous for a 2.7 kg robot
FOOT_SITE_RADIUS = 1.3 * K.FOOT_RADIUS  # touch-sensor site, slightly larger than the foot sphere

JOINT_NAMES: tuple[str, ...] = tuple(
    f"{leg.name}_{j}" for leg in K.LEGS for j in ("hip_roll", "hip_pitch", "knee")
)

# Collision bits: terrain collides with robot geoms, robot geoms never with each other.
_TERRAIN_CONTYPE, _TERRAIN_CONAFF = 1, 0
_ROBOT_CONTYPE, _ROBOT_CONAFF = 0, 1


def _board_geometry(board: BoardLike) -> tuple[int, int, float, float, float, float]:
    h = np.asarray(board.heights, dtype=float)
    if h.ndim != 2 or min(h.shape) < 2:
        raise ValueError(f"board heights must be a 2-D array of at least 2x2 cells, got shape {h.shape}")
    if not np.all(np.isfinite(h)) or h.min() < 0.0 or h.max() > MAX_TERRAIN_HEIGHT + 1e-9:
        raise ValueError(f"board heights must be finite and in [0, {MAX_TERRAIN_HEIGHT}] m")
    nx, ny = h.shape
    res = float(board.resolution)
    half_x = (nx - 1) * res / 2.0
    half_y = (ny - 1) * res / 2.0
    cx = half_x
    cy = -float(board.width) / 2.0 + half_y
    return nx, ny, half_x, half_y, cx, cy


def heightfield_data(board: BoardLike) -> np.ndarray:
    """Normalised elevations for ``model.hfield_data``: row-major (y rows, x columns) in [0, 1]."""
    _board_geometry(board)
    h = np.asarray(board.heights, dtype=float)
    return (h.T / MAX_TERRAIN_HEIGHT).astype(np.float32).ravel()


def build_spec(board: BoardLike) -> mujoco.MjSpec:
    """The LittleDog over an (empty) heightfield with the board's size and resolution."""
    nx, ny, half_x, half_y, cx, cy = _board_geometry(board)
    spec = mujoco.MjSpec()
    spec.modelname = "littledog"
    spec.compiler.degree = False  # all angles in this package are radians
    opt = spec.option
    opt.timestep = TIMESTEP
    opt.iterations = SOLVER_ITERATIONS
    opt.ls_iterations = LS_ITERATIONS
    opt.solver = mujoco.mjtSolver.mjSOL_NEWTON
    opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    opt.cone = mujoco.mjtCone.mjCONE_PYRAMIDAL
    spec.visual.global_.offwidth = 960
    spec.visual.global_.offheight = 720
    spec.stat.extent = 1.0

    spec.add_texture(
        name="grid", type=mujoco.mjtTexture.mjTEXTURE_2D, builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
        rgb1=[0.55, 0.5, 0.42], rgb2=[0.45, 0.4, 0.33], width=64, height=64,
    )
    spec.add_material(name="terrain", textures=["", "grid"], texrepeat=[20, 20], texuniform=True)

    hf = spec.add_hfield()
    hf.name = "terrain"
    hf.nrow = ny
    hf.ncol = nx
    hf.size = [half_x, half_y, MAX_TERRAIN_HEIGHT, HFIELD_BASE]
    hf.userdata = np.zeros(nx * ny).tolist()  # elevations are filled after compilation
    world = spec.worldbody
    world.add_light(pos=[0.0, 0.0, 3.0], dir=[0.0, 0.0, -1.0], type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL, diffuse=[0.7, 0.7, 0.7])
    world.add_geom(
        name="terrain", type=mujoco.mjtGeom.mjGEOM_HFIELD, hfieldname="terrain", pos=[cx, cy, 0.0],
        contype=_TERRAIN_CONTYPE, conaffinity=_TERRAIN_CONAFF, material="terrain",
    )
    # Ground beyond the board, 2 mm below it so that it never doubles the board's contacts.
    world.add_geom(
        name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0.0, 0.0, 0.05], pos=[cx, cy, -0.002],
        contype=_TERRAIN_CONTYPE, conaffinity=_TERRAIN_CONAFF, rgba=[0.3, 0.32, 0.35, 1.0],
    )

    trunk = world.add_body(name="trunk", pos=[board.start_x, 0.0, K.NOMINAL_BODY_HEIGHT])
    trunk.add_freejoint(name="root")
    trunk.add_geom(
        name="trunk", type=mujoco.mjtGeom.mjGEOM_BOX, size=list(TRUNK_HALF_SIZE), mass=TRUNK_MASS,
        contype=_ROBOT_CONTYPE, conaffinity=_ROBOT_CONAFF, rgba=[0.2, 0.25, 0.3, 1.0],
    )
    trunk.add_site(name="imu", pos=[0.0, 0.0, 0.0])
    # Touch site a little larger than the trunk box: any trunk-terrain contact is a fall.
    trunk.add_site(
        name="trunk_touch", type=mujoco.mjtGeom.mjGEOM_BOX, size=[s + 0.003 for s in TRUNK_HALF_SIZE],
        rgba=[0, 0, 0, 0],
    )
    trunk.add_camera(
        name="track", mode=mujoco.mjtCamLight.mjCAMLIGHT_TRACKCOM, pos=[-0.35, -0.9, 0.6],
        xyaxes=[1.0, -0.3, 0.0, 0.15, 0.5, 0.85],
    )

    for leg in K.LEGS:
        n = leg.name
        lim = K.JOINT_LIMITS[leg]
        side = K.LATERAL_SIGN[leg]
        hip = trunk.add_body(name=f"{n}_hip", pos=K.HIP_POSITIONS[leg].tolist())
        hip.add_joint(name=f"{n}_hip_roll", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[1, 0, 0], range=lim[0].tolist())
        hip.add_geom(
            type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[0.012, 0.012], mass=HIP_MASS,
            quat=[0.7071068, 0.0, 0.7071068, 0.0], contype=_ROBOT_CONTYPE, conaffinity=0, rgba=[0.3, 0.3, 0.3, 1],
        )
        thigh = hip.add_body(name=f"{n}_thigh", pos=[0.0, side * K.HIP_LATERAL_OFFSET, 0.0])
        thigh.add_joint(name=f"{n}_hip_pitch", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 1, 0], range=lim[1].tolist())
        thigh.add_geom(
            name=f"{n}_thigh", type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[LEG_RADIUS, 0.0], mass=THIGH_MASS,
            fromto=[0.0, 0.0, 0.0, 0.0, 0.0, -K.UPPER_LEG_LENGTH], friction=list(LEG_FRICTION),
            contype=_ROBOT_CONTYPE, conaffinity=_ROBOT_CONAFF, rgba=[0.75, 0.55, 0.1, 1.0],
        )
        shank = thigh.add_body(name=f"{n}_shank", pos=[0.0, 0.0, -K.UPPER_LEG_LENGTH])
        shank.add_joint(name=f"{n}_knee", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 1, 0], range=lim[2].tolist())
        shank_end = K.LOWER_LEG_LENGTH - K.FOOT_RADIUS - LEG_RADIUS
        shank.add_geom(
            name=f"{n}_shank", type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[0.6 * LEG_RADIUS, 0.0],
            mass=SHANK_MASS * (1.0 - R.FOOT_MASS_FRACTION), fromto=[0.0, 0.0, 0.0, 0.0, 0.0, -shank_end], friction=list(LEG_FRICTION),
            contype=_ROBOT_CONTYPE, conaffinity=_ROBOT_CONAFF, rgba=[0.8, 0.8, 0.82, 1.0],
        )
        shank.add_geom(
            name=f"{n}_foot", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[K.FOOT_RADIUS, 0, 0],
            pos=[0.0, 0.0, -K.LOWER_LEG_LENGTH], mass=SHANK_MASS * R.FOOT_MASS_FRACTION, friction=list(FOOT_FRICTION),
            solref=list(FOOT_SOLREF), solimp=list(FOOT_SOLIMP), condim=3, priority=1,
            contype=_ROBOT_CONTYPE, conaffinity=_ROBOT_CONAFF, rgba=[0.1, 0.1, 0.1, 1.0],
        )
        shank.add_site(name=f"{n}_foot", pos=[0.0, 0.0, -K.LOWER_LEG_LENGTH], size=[FOOT_SITE_RADIUS, 0, 0])

    for leg in K.LEGS:
        for j in ("hip_roll", "hip_pitch", "knee"):
            name = f"{leg.name}_{j}"
            joint_range = K.JOINT_LIMITS[leg, ("hip_roll", "hip_pitch", "knee").index(j)]
            act = spec.add_actuator(name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
            act.set_to_position(kp=SERVO_KP, kv=SERVO_KV)
            act.ctrlrange = joint_range.tolist()
            act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
            act.forcerange = [-SERVO_TORQUE, SERVO_TORQUE]
            act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
            jnt = spec.joint(name)
            jnt.armature = JOINT_ARMATURE
            jnt.damping = [JOINT_DAMPING, 0.0, 0.0]  # MuJoCo 4 takes polynomial coefficients
    for leg in K.LEGS:
        spec.add_sensor(
            name=f"{leg.name}_touch", type=mujoco.mjtSensor.mjSENS_TOUCH, objtype=mujoco.mjtObj.mjOBJ_SITE,
            objname=f"{leg.name}_foot",
        )
    spec.add_sensor(
        name="trunk_touch", type=mujoco.mjtSensor.mjSENS_TOUCH, objtype=mujoco.mjtObj.mjOBJ_SITE,
        objname="trunk_touch",
    )
    return spec


def build_model(board: BoardLike) -> mujoco.MjModel:
    """Compile the model for ``board`` and fill its heightfield."""
    model = build_spec(board).compile()
    model.hfield_data[:] = heightfield_data(board)
    return model


@dataclass(frozen=True)
class _Index:
    """Addresses into qpos/qvel/ctrl/sensordata, resolved once per compiled model."""

    joint_qpos: np.ndarray
    joint_qvel: np.ndarray
    foot_geoms: np.ndarray
    leg_geoms: frozenset
    trunk_geom: int
    terrain_geoms: frozenset
    touch_adr: np.ndarray
    trunk_touch_adr: int
    trunk_body: int


class LittleDogSim:
    """A compiled LittleDog over one board: model, data, named indices and state helpers.

    Boards of the same grid shape are swapped in place (``set_board``); another shape rebuilds the
    model, which a caller holding a ``mujoco.Renderer`` must notice through ``model`` identity.
    """

    def __init__(self, board: BoardLike):
        self.board = board
        self.model = build_model(board)
        self.data = mujoco.MjData(self.model)
        self._index()
        self.reset()

    def _index(self) -> None:
        m = self.model
        jid = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n) for n in JOINT_NAMES]
        foot = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"{leg.name}_foot") for leg in K.LEGS]
        legs = [
            mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"{leg.name}_{part}")
            for leg in K.LEGS
            for part in ("thigh", "shank")
        ]
        touch = [m.sensor_adr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, f"{leg.name}_touch")] for leg in K.LEGS]
        terrain = {mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, n) for n in ("terrain", "floor")}
        self.idx = _Index(
            joint_qpos=m.jnt_qposadr[jid].copy(),
            joint_qvel=m.jnt_dofadr[jid].copy(),
            foot_geoms=np.array(foot),
            leg_geoms=frozenset(legs),
            trunk_geom=mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "trunk"),
            terrain_geoms=frozenset(terrain),
            touch_adr=np.array(touch),
            trunk_touch_adr=int(m.sensor_adr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, "trunk_touch")]),
            trunk_body=mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "trunk"),
        )
        h = np.asarray(self.board.heights, dtype=float)
        self._ground_rows = h.tolist()
        self._ground_res = float(self.board.resolution)
        self._ground_y0 = -float(self.board.width) / 2.0

    # --- board -----------------------------------------------------------------------------
    def set_board(self, board: BoardLike, context: Optional[mujoco.MjrContext] = None) -> bool:
        """Swap the terrain; returns True when the model had to be rebuilt (new grid shape)."""
        same = (
            np.shape(board.heights) == np.shape(self.board.heights)
            and float(board.resolution) == float(self.board.resolution)
            and float(board.width) == float(self.board.width)
        )
        self.board = board
        if not same:
            self.model = build_model(board)
            self.data = mujoco.MjData(self.model)
            self._index()
            return True
        self.model.hfield_data[:] = heightfield_data(board)
        self._ground_rows = np.asarray(board.heights, dtype=float).tolist()
        if context is not None:
            mujoco.mjr_uploadHField(self.model, context, 0)
        return False

    def ground_height(self, x: float, y: float) -> float:
        """Terrain height under a world point (max of the 4 surrounding vertices; 0 off the board).

        Scalar and allocation-free: called every control tick by the fall check.
        """
        rows = self._ground_rows
        fx = x / self._ground_res
        fy = (y - self._ground_y0) / self._ground_res
        ix, iy = math.floor(fx), math.floor(fy)
        best = 0.0
        nx, ny = len(rows), len(rows[0])
        for i in (ix, ix + 1):
            if 0 <= i < nx:
                row = rows[i]
                for j in (iy, iy + 1):
                    if 0 <= j < ny and row[j] > best:
                        best = row[j]
        return best

    # --- state -----------------------------------------------------------------------------
    def reset(self, x: Optional[float] = None, y: float = 0.0, yaw: float = 0.0) -> None:
        """Stand in the nominal stance above the terrain at (x, y), feet just touching it."""
        x = float(self.board.start_x if x is None else x)
        mujoco.mj_resetData(self.model, self.data)
        pose = K.BodyPose(x, y, 0.0, yaw=yaw)
        feet = K.home_foot_world(pose)
        ground = K.terrain_height(self.board, feet[:, 0], feet[:, 1])
        z = float(np.mean(ground)) + K.NOMINAL_BODY_HEIGHT
        self.data.qpos[:3] = (x, y, z)
        self.data.qpos[3:7] = (np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2))
        q = np.concatenate([K.inverse_kinematics(leg, K.HOME_FOOT_POSITIONS[leg]) for leg in K.LEGS])
        self.data.qpos[self.idx.joint_qpos] = q
        self.data.ctrl[:] = q
        mujoco.mj_forward(self.model, self.data)

    @property
    def time(self) -> float:
        return float(self.data.time)

    def joint_angles(self) -> np.ndarray:
        return self.data.qpos[self.idx.joint_qpos].copy()

    def joint_velocities(self) -> np.ndarray:
        return self.data.qvel[self.idx.joint_qvel].copy()

    def body_position(self) -> np.ndarray:
        return self.data.qpos[:3].copy()

    def body_quat(self) -> np.ndarray:
        return self.data.qpos[3:7].copy()

    def body_rpy(self) -> np.ndarray:
        """Roll, pitch (nose-down positive, as ``kinematics.BodyPose``), yaw of the trunk."""
        w, x, y, z = self.data.qpos[3:7]
        roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
        pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
        yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
        return np.array([roll, pitch, yaw])

    def tilt(self) -> float:
        """Angle between the trunk's z axis and the world's (rad)."""
        zz = self.data.xmat[self.idx.trunk_body, 8]
        return float(np.arccos(np.clip(zz, -1.0, 1.0)))

    def foot_positions(self) -> np.ndarray:
        """World positions (4, 3) of the foot-sphere centres."""
        return self.data.geom_xpos[self.idx.foot_geoms].copy()

    def foot_forces(self) -> np.ndarray:
        """Touch-sensor normal forces (4,) in newtons."""
        return self.data.sensordata[self.idx.touch_adr].copy()

    def contact_summary(self) -> tuple[float, bool, bool]:
        """(deepest foot penetration in m, trunk touches terrain, a thigh/shank touches terrain)."""
        deepest, trunk, leg = 0.0, False, False
        feet = set(self.idx.foot_geoms.tolist())
        for i in range(self.data.ncon):
            c = self.data.contact[i]
            g = c.geom2 if c.geom1 in self.idx.terrain_geoms else c.geom1
            if g in feet:
                deepest = max(deepest, -float(c.dist))
            elif g == self.idx.trunk_geom:
                trunk = trunk or c.dist < 0.0
            elif g in self.idx.leg_geoms:
                leg = leg or c.dist < 0.0
        return deepest, trunk, leg
