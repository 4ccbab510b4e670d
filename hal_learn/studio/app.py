"""The studio's ASGI app (Starlette) and ``serve``, which ``hal studio`` runs under uvicorn.

Every request that changes something is a POST with a JSON object; the answer is the domain's
whole state (what the page draws), so the page never guesses. A request the studio refuses
(bad JSON, a foothold off the board, an unreachable cell, a stale plan) gets a 400 whose body is
``{"error": "<what was wrong>"}`` and changes nothing: each session validates everything before
it touches its advice, and its advice files are written atomically. The sessions do the work in
a worker thread, one request at a time per domain (a lock), so the event loop keeps answering.
"""

from __future__ import annotations

import json
import logging
import os
import socket
import sys
import threading
import time
from contextlib import asynccontextmanager
from pathlib import Path
from typing import Callable

from starlette.applications import Starlette
from starlette.concurrency import run_in_threadpool
from starlette.requests import Request
from starlette.responses import FileResponse, JSONResponse, Response
from starlette.routing import Mount, Route
from starlette.staticfiles import StaticFiles

from ._common import StudioError

__all__ = ["create_app", "serve", "DEFAULT_PORT", "DEFAULT_ADVICE_DIR"]

STATIC = Path(__file__).with_name("static")
DEFAULT_PORT = 8765
#: Where the studio keeps a person's advice unless told otherwise (not the committed
#: synthetic expert's advice/quadruped/, which a session would overwrite).
DEFAULT_ADVICE_DIR = Path("runs/studio")
#: Largest request body accepted (bytes): a stroke of MAX_POINTS points is about 150 kB.
MAX_BODY = 1_000_000

log = logging.getLogger("hal_learn.studio")


class _Sessions:
    """The two domain sessions, built on first use (the terrain one takes a few seconds)."""

    def __init__(self, advice_dir: Path, board: str, grid_seed: int, reward_seed: int) -> None:
        self.advice_dir, self.board, self.grid_seed, self.reward_seed = advice_dir, board, grid_seed, reward_seed
        # One lock per domain: the gridworld answers while the terrain session is still warming.
        self._terrain_lock = threading.Lock()
        self._grid_lock = threading.Lock()
        self._terrain = None
        self._grid = None

    def terrain(self):
        with self._terrain_lock:
            if self._terrain is None:
                from .terrain import TerrainSession

                self._terrain = TerrainSession(self.advice_dir, board=self.board)
            return self._terrain

    def grid(self):
        with self._grid_lock:
            if self._grid is None:
                from .gridworld import GridSession

                self._grid = GridSession(self.advice_dir, seed=self.grid_seed, reward_seed=self.reward_seed)
            return self._grid


async def _json_body(request: Request) -> dict:
    raw = await request.body()
    if len(raw) > MAX_BODY:
        raise StudioError(f"the request body is {len(raw)} bytes; at most {MAX_BODY} are accepted")
    if not raw.strip():
        return {}
    try:
        body = json.loads(raw, parse_constant=lambda c: (_ for _ in ()).throw(StudioError(f"{c} is not a JSON number")))
    except json.JSONDecodeError as exc:
        raise StudioError(f"the request body is not valid JSON: {exc.msg} at line {exc.lineno} column {exc.colno}") from None
    except RecursionError:
        raise StudioError("the request body is nested too deeply") from None
    if not isinstance(body, dict):
        raise StudioError(f"the request body must be a JSON object, got {type(body).__name__}")
    return body


def _error(status: int, message: str) -> JSONResponse:
    return JSONResponse({"error": message}, status_code=status)


def _action(get_session: Callable, work: Callable[[object, dict], object], message: Callable[[object, object], str] | None = None):
    """A POST endpoint: parse the body, run ``work(session, body)`` under the session's lock in
    a worker thread, answer the new state (and what work returned, if a dict)."""

    async def endpoint(request: Request) -> Response:
        t0 = time.perf_counter()
        try:
            body = await _json_body(request)

            def run():
                session = get_session()
                with session.lock:
                    out = work(session, body)
                    return out, session.state(), (message(session, out) if message else "")

            out, state, msg = await run_in_threadpool(run)
        except StudioError as exc:
            return _error(400, str(exc))
        except Exception as exc:  # a bug, not a bad request: say so, keep serving
            log.exception("studio request %s failed", request.url.path)
            return _error(500, f"internal error ({type(exc).__name__}: {exc})")
        doc = {"state": state, "message": msg, "seconds": round(time.perf_counter() - t0, 3)}
        if isinstance(out, dict):
            doc["result"] = out
        return JSONResponse(doc)

    return endpoint


def _getter(get_session: Callable):
    async def endpoint(request: Request) -> Response:
        def run():
            session = get_session()
            with session.lock:
                return session.state()

        try:
            return JSONResponse({"state": await run_in_threadpool(run)})
        except StudioError as exc:
            return _error(400, str(exc))

    return endpoint


def _png(get_session: Callable, picture: Callable[[object, Request], bytes]):
    async def endpoint(request: Request) -> Response:
        def run():
            session = get_session()
            with session.lock:
                return picture(session, request)

        try:
            data = await run_in_threadpool(run)
        except StudioError as exc:
            return _error(400, str(exc))
        return Response(data, media_type="image/png", headers={"Cache-Control": "no-store"})

    return endpoint


def create_app(
    advice_dir: str | os.PathLike = DEFAULT_ADVICE_DIR,
    *,
    board: str = "training",
    grid_seed: int = 0,
    reward_seed: int = 0,
    warm: bool = True,
) -> Starlette:
    """The studio's ASGI app. ``warm`` builds the terrain session at startup in a thread (its
    board caches take a few seconds), so the first page load does not wait for all of it."""
    sessions = _Sessions(Path(advice_dir), board, int(grid_seed), int(reward_seed))
    T, G = sessions.terrain, sessions.grid

    def walk_message(s, out) -> str:
        w = out["walk"]
        if w["success"]:
            return f"crossed in {w['crossing_time']:.1f} s (simulated)"
        return ("fell: " + w["fall_reason"]) if w["fell"] else f"stopped at x = {w['final_trunk_x']:.2f} m, short of the goal line"

    routes = [
        Route("/", lambda request: FileResponse(STATIC / "index.html")),
        Mount("/static", StaticFiles(directory=STATIC), name="static"),
        Route("/api/terrain", _getter(T)),
        Route("/api/terrain/heightmap.png", _png(T, lambda s, r: s.heightmap_png(r.query_params.get("board")))),
        Route("/api/terrain/board", _action(T, lambda s, b: s.set_board(b.get("board")), lambda s, o: f"board {s.board_name}"), methods=["POST"]),
        Route("/api/terrain/body-path", _action(T, lambda s, b: s.set_body_path(b), lambda s, o: f"body path saved to {s.body_file}"), methods=["POST"]),
        Route("/api/terrain/candidates", _action(T, lambda s, b: s.candidates(b)), methods=["POST"]),
        Route("/api/terrain/correction", _action(T, lambda s, b: s.correct(b), lambda s, o: f"{len(s.corrections)} corrections saved to {s.corrections_file}"), methods=["POST"]),
        Route("/api/terrain/learn", _action(T, lambda s, b: s.learn(), lambda s, o: f"learned: {s.weights_label}"), methods=["POST"]),
        Route("/api/terrain/reset", _action(T, lambda s, b: s.reset_weights(), lambda s, o: "back to the default weights"), methods=["POST"]),
        Route("/api/terrain/walk", _action(T, lambda s, b: s.walk(), walk_message), methods=["POST"]),
        Route("/api/terrain/undo", _action(T, lambda s, b: s.undo_last(), lambda s, o: f"undid the {o}"), methods=["POST"]),
        Route("/api/gridworld", _getter(G)),
        Route("/api/gridworld/heatmap.png", _png(G, lambda s, r: s.heatmap_png(r.query_params.get("map", "true")))),
        Route("/api/gridworld/world", _action(G, lambda s, b: s.set_world(b.get("seed")), lambda s, o: f"world seed {s.seed}"), methods=["POST"]),
        Route("/api/gridworld/room-path", _action(G, lambda s, b: s.set_room_path(b), lambda s, o: f"room path saved to {s.room_file}"), methods=["POST"]),
        Route("/api/gridworld/greedy", _action(G, lambda s, b: s.add_greedy(b), lambda s, o: f"{len(s.greedy)} greedy choices saved to {s.greedy_file}"), methods=["POST"]),
        Route("/api/gridworld/learn", _action(G, lambda s, b: s.learn(), lambda s, o: f"learned: {s.weights_label}"), methods=["POST"]),
        Route("/api/gridworld/undo", _action(G, lambda s, b: s.undo_last(), lambda s, o: f"undid the {o}"), methods=["POST"]),
    ]

    @asynccontextmanager
    async def lifespan(app):
        if warm:
            threading.Thread(target=_warm, args=(sessions,), daemon=True, name="studio-warm").start()
        yield

    app = Starlette(routes=routes, lifespan=lifespan)
    app.state.sessions = sessions  # for benchmarks and tests that look inside
    return app


def _warm(sessions: _Sessions) -> None:
    try:
        sessions.terrain()
        sessions.grid()
    except Exception:  # reported again, as a 400 or 500, on the first request that needs it
        log.exception("warming the studio failed")


def serve(
    advice_dir: str | os.PathLike = DEFAULT_ADVICE_DIR,
    *,
    port: int = DEFAULT_PORT,
    board: str = "training",
    grid_seed: int = 0,
    reward_seed: int = 0,
) -> int:
    """Serve the studio on 127.0.0.1:port (0: any free port) and print its URL; blocks until
    interrupted."""
    import uvicorn

    # Offscreen MuJoCo frames for "Walk" on machines without a display (as the Makefile sets).
    os.environ.setdefault("MUJOCO_GL", "egl")
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind(("127.0.0.1", int(port)))
    except OSError as exc:
        sock.close()
        raise SystemExit(f"hal: error: cannot listen on 127.0.0.1:{port} ({exc.strerror}); pick another --port, or 0 for any free one")
    host, bound = sock.getsockname()[:2]
    app = create_app(advice_dir, board=board, grid_seed=grid_seed, reward_seed=reward_seed)
    server = uvicorn.Server(uvicorn.Config(app, log_level="warning", lifespan="on"))
    print(f"HAL advice studio: http://{host}:{bound}/  (advice files in {Path(advice_dir).resolve()}; Ctrl-C stops)", flush=True)
    try:
        server.run(sockets=[sock])
    finally:
        sock.close()
    return 0


if __name__ == "__main__":  # python -m hal_learn.studio.app [PORT]
    sys.exit(serve(port=int(sys.argv[1]) if len(sys.argv) > 1 else DEFAULT_PORT))
