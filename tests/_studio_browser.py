"""Drive the advice studio in a real browser: Debian's headless Chromium under Playwright.

The shared driver of ``tests/test_studio_browser.py`` and of the closing note's measurement of
how long the paper's amount of advice takes through the page. It starts ``hal studio --port 0``
as a subprocess (the real command, on a free localhost port), launches /usr/bin/chromium with a
fresh profile and no network of its own, and moves the mouse as a person would: strokes are
drawn point by point with the button held, footsteps and candidates are clicked where the page
draws them.

    python tests/_studio_browser.py --screenshots leaderboards   # the README's two screenshots
    python tests/_studio_browser.py --paper                      # one body path + 20 corrections, timed

Never ``playwright install``: it downloads a browser, which this project does not do.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # run as a script: import this checkout's hal_envs
    sys.path.insert(0, str(ROOT))
CHROMIUM = os.environ.get("HAL_STUDIO_CHROMIUM", "/usr/bin/chromium")
# Flags for a sandboxed root run with no network: without the background-networking ones,
# Chromium keeps trying to reach Google's hosts.
CHROMIUM_ARGS = [
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
]
VIEWPORT = {"width": 1600, "height": 1000}


def browser_missing_reason() -> str | None:
    """Why the browser tests cannot run here, or None when they can."""
    try:
        import playwright  # noqa: F401
    except ImportError:
        return "playwright (Python) is not installed: pip install -e '.[studio,test]'"
    if not (os.path.isfile(CHROMIUM) and os.access(CHROMIUM, os.X_OK)):
        return f"no Chromium at {CHROMIUM}: `apt-get install -y chromium` (make install-test does it where apt-get exists)"
    return None


class Server:
    """``hal studio --port 0`` in a subprocess; ``url`` once it prints it."""

    def __init__(self, advice_dir: Path, *extra: str, timeout: float = 120.0) -> None:
        env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"), PYTHONUNBUFFERED="1")
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "hal_learn.cli", "studio", "--port", "0", "--advice-dir", str(advice_dir), *extra],
            cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
        )
        t0 = time.monotonic()
        self.url = None
        lines = []
        while time.monotonic() - t0 < timeout:
            line = self.proc.stdout.readline()
            if not line:
                break
            lines.append(line)
            m = re.search(r"(http://127\.0\.0\.1:\d+/)", line)
            if m:
                self.url = m.group(1)
                break
        if self.url is None:
            self.close()
            raise RuntimeError("hal studio did not print its URL:\n" + "".join(lines))

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()


class Browser:
    """Chromium with a fresh profile, one page."""

    def __init__(self) -> None:
        from playwright.sync_api import sync_playwright

        self._pw = sync_playwright().start()
        self._profile = tempfile.mkdtemp(prefix="hal-studio-chromium-")
        self.context = self._pw.chromium.launch_persistent_context(
            self._profile, executable_path=CHROMIUM, args=CHROMIUM_ARGS, headless=True, viewport=VIEWPORT,
        )
        self.page = self.context.pages[0] if self.context.pages else self.context.new_page()
        self.page.set_default_timeout(120_000)

    def close(self) -> None:
        try:
            self.context.close()
        finally:
            self._pw.stop()
            shutil.rmtree(self._profile, ignore_errors=True)


class StudioPage:
    """Gestures on the studio page, in board metres or grid cells."""

    def __init__(self, page, url: str) -> None:
        self.page = page
        self.url = url

    # --- waiting ------------------------------------------------------------------------------
    def idle(self) -> None:
        """Wait until no request is in flight (the busy indicator is gone)."""
        self.page.wait_for_function("window.studio && window.studio.inflight === 0")

    def open(self, domain: str) -> None:
        self.page.goto(self.url + "#" + domain)
        self.page.wait_for_function(f"window.studio && window.studio['{domain}'].state !== null")
        self.idle()

    def state(self, domain: str) -> dict:
        return self.page.evaluate(f"window.studio['{domain}'].state")

    def error(self) -> str | None:
        el = self.page.locator("#error")
        return el.text_content() if el.is_visible() else None

    # --- terrain ------------------------------------------------------------------------------
    def _client(self, canvas: str, pts, view: str = "terrainView") -> list[list[float]]:
        """Client (CSS px) coordinates of board points on a terrain canvas."""
        return self.page.evaluate(
            """([id, pts, loupe]) => {
                const c = document.getElementById(id), r = c.getBoundingClientRect(), T = window.studio.terrain;
                const v = loupe ? T.loupe : { u0: 0, v0: 0, k: c.width / T.state.board.length, W: T.state.board.width };
                return pts.map(([x, y]) => [r.left + (x - v.u0) * v.k * r.width / c.width,
                                            r.top + (v.W / 2 - y - v.v0) * v.k * r.height / c.height]);
            }""",
            [canvas, [list(map(float, p)) for p in pts], view == "loupe"],
        )

    def terrain_mode(self, mode: str) -> None:
        self.page.check(f'input[name="t-mode"][value="{mode}"]')

    def draw_body_path(self, xy) -> None:
        """Press, drag through the points (board metres), release: one stroke."""
        self.terrain_mode("draw")
        pts = self._client("t-canvas", xy)
        m = self.page.mouse
        m.move(*pts[0])
        m.down()
        for p in pts[1:]:
            m.move(*p, steps=2)
        m.up()
        self.idle()

    def pick_footstep(self, step: int) -> dict:
        """Click footstep ``step`` of the plan drawn on the board; returns its candidates."""
        self.terrain_mode("correct")
        f = self.state("terrain")["plan"]["footsteps"][step]
        (x, y), = self._client("t-canvas", [(f["x"], f["y"])])
        self.page.mouse.click(x, y)
        self.idle()
        self.page.wait_for_function(f"window.studio.terrain.sel && window.studio.terrain.sel.step === {step}")
        return self.page.evaluate("window.studio.terrain.sel")

    def click_foothold(self, x: float, y: float, *, loupe: bool = True) -> None:
        """Click a point of the board (in the close-up by default, as a person would)."""
        (cx, cy), = self._client("t-loupe" if loupe else "t-canvas", [(x, y)], "loupe" if loupe else "terrainView")
        self.page.mouse.click(cx, cy)
        self.idle()

    def correct(self, step: int, x: float, y: float) -> None:
        self.pick_footstep(step)
        self.click_foothold(x, y)

    def press(self, button_id: str) -> None:
        self.page.click("#" + button_id)
        self.idle()

    # --- gridworld ----------------------------------------------------------------------------
    def _cell_client(self, cells) -> list[list[float]]:
        return self.page.evaluate(
            """(cells) => {
                const c = document.getElementById('g-canvas'), r = c.getBoundingClientRect(), n = window.studio.gridworld.state.world.size;
                return cells.map(([row, col]) => [r.left + (col + 0.5) * r.width / n, r.top + (row + 0.5) * r.height / n]);
            }""",
            [list(map(int, c)) for c in cells],
        )

    def draw_rooms(self, rooms) -> None:
        """One stroke through the centres of the rooms, in order."""
        self.page.check('input[name="g-mode"][value="rooms"]')
        st = self.state("gridworld")["world"]
        k, p = st["rooms_per_side"], st["pitch"]
        pts = self._cell_client([((r // k) * p + p // 2, (r % k) * p + p // 2) for r in rooms])
        m = self.page.mouse
        m.move(*pts[0])
        m.down()
        for q in pts[1:]:
            m.move(*q, steps=8)
        m.up()
        self.idle()

    def greedy(self, state, chosen) -> None:
        self.page.check('input[name="g-mode"][value="greedy"]')
        a, b = self._cell_client([state, chosen])
        self.page.mouse.click(*a)
        self.page.mouse.click(*b)
        self.idle()


def expert_corrections(n: int):
    """The synthetic expert's n corrections of the default-weight plan on the training board:
    (step, expert's foothold x, y) in step order, as ``hal quadruped advice`` collects them."""
    from hal_envs.quadruped import terrain
    from hal_envs.quadruped.expert import footstep_corrections
    from hal_envs.quadruped.planner import plan_crossing

    board = terrain.training_board()
    return [(c.step, float(c.expert_position[0]), float(c.expert_position[1])) for c in footstep_corrections(board, None, n, plan=plan_crossing(board))]


def expert_body_xy():
    from hal_envs.quadruped import terrain
    from hal_envs.quadruped.bodypath import body_path_model
    from hal_envs.quadruped.expert import expert_body_path

    board = terrain.training_board()
    return body_path_model(board).path_xy(expert_body_path(board)).tolist()


def paper_session(advice_dir: Path) -> dict:
    """The paper's amount of advice through the page, timed: one body path, 20 corrections, Learn."""
    times = {}
    body, corr = expert_body_xy(), expert_corrections(20)  # where to click: not part of the timing
    t0 = time.perf_counter()
    server = Server(advice_dir)
    times["server start (hal studio until it prints its URL)"] = time.perf_counter() - t0
    browser = Browser()
    try:
        sp = StudioPage(browser.page, server.url)
        t = time.perf_counter()
        sp.open("terrain")
        times["page open, first plan drawn"] = time.perf_counter() - t
        t = time.perf_counter()
        sp.draw_body_path(body)
        times["draw the body path (one stroke, %d points)" % len(body)] = time.perf_counter() - t
        per = []
        for step, x, y in corr:
            t = time.perf_counter()
            sp.correct(step, x, y)
            per.append(time.perf_counter() - t)
            if sp.error():
                raise RuntimeError(f"correction at step {step} refused: {sp.error()}")
        times["20 corrections (pick footstep + click foothold), total"] = sum(per)
        times["one correction, median"] = sorted(per)[len(per) // 2]
        t = time.perf_counter()
        sp.press("t-learn")
        times["Learn (fit HAL + replan, round trip)"] = time.perf_counter() - t
        times["all of it, from `hal studio` to the learned plan on the page"] = time.perf_counter() - t0
        state = sp.state("terrain")
        return {"times": times, "fit": state["fit"], "n_corrections": state["advice"]["n_corrections"]}
    finally:
        browser.close()
        server.close()


def screenshots(out: Path, advice_dir: Path, *, walk: bool = True) -> list[Path]:
    """The README's pictures: the terrain domain after advice, Learn (and Walk); the gridworld
    after a room path, greedy choices and Learn."""
    server = Server(advice_dir)
    browser = Browser()
    paths = []
    try:
        sp = StudioPage(browser.page, server.url)
        sp.open("terrain")
        sp.draw_body_path(expert_body_xy())
        for step, x, y in expert_corrections(20):
            sp.correct(step, x, y)
        sp.press("t-learn")
        if walk:
            sp.press("t-walk")
        step, x, y = expert_corrections(1)[0]
        st = sp.state("terrain")
        sp.pick_footstep(min(step, st["plan"]["n_steps"] - 1))
        paths.append(out / "studio-terrain.png")
        browser.page.screenshot(path=str(paths[-1]), full_page=True)
        from hal_envs.gridworld import Expert, make_gridworld, true_weights

        sp.open("gridworld")
        ex = Expert(make_gridworld(0), true_weights(0))
        sp.draw_rooms(ex.optimal_room_path.tolist())
        lay = ex.world.layout
        for s in ex.trajectory[5:200:40]:
            g = ex.greedy(int(s))
            sp.greedy(lay.state_cell[g.state].tolist(), lay.state_cell[g.chosen].tolist())
        sp.press("g-learn")
        paths.append(out / "studio-gridworld.png")
        browser.page.screenshot(path=str(paths[-1]), full_page=True)
    finally:
        browser.close()
        server.close()
    return paths


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--screenshots", type=Path, default=None, help="folder to write studio-terrain.png and studio-gridworld.png to")
    ap.add_argument("--paper", action="store_true", help="time one body path + 20 corrections + Learn through the page")
    ap.add_argument("--no-walk", action="store_true", help="screenshots without a Walk")
    args = ap.parse_args()
    reason = browser_missing_reason()
    if reason:
        print(reason, file=sys.stderr)
        return 1
    with tempfile.TemporaryDirectory(prefix="hal-studio-") as tmp:
        if args.screenshots:
            for p in screenshots(args.screenshots, Path(tmp) / "shots", walk=not args.no_walk):
                print(f"wrote {p}")
        if args.paper:
            res = paper_session(Path(tmp) / "paper")
            for k, v in res["times"].items():
                print(f"{k:60s} {v:7.2f} s")
            print(f"fit: {res['fit']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
