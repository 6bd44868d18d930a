"""Run by test_window.py under xvfb-run: a scripted session of the real glfw window.

A demo source bends the arms, the real optimizer (small budget) suggests in
its worker process, the script waits for a suggestion while frames flow,
saves a screenshot with the ghost (P), sends (S), toggles the ghost off (G),
asks for a fresh solve (O) and waits for it, saves the last frame and quits (Esc). Prints a JSON summary on stdout.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from dessin.view.live_suggestion import LiveSuggester, default_optimize
from dessin.view.pose_source import DemoSource
from dessin.view.window import Viewer

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from view.conftest import standing  # noqa: E402


def main(out: Path) -> None:
    suggester = LiveSuggester(default_optimize)
    source = DemoSource(standing(elbow_l=(0, 0, -30)), speed=0.0)  # frozen: one suggestion is enough
    sent = []
    viewer = Viewer(source, suggester=suggester, on_send=sent.append, size=(640, 400), vsync=False)
    viewer.screenshot_dir = str(out)
    state = {"phase": "waiting", "busy_frames": 0, "t0": time.monotonic(), "at": 0}

    def on_frame(v: Viewer, i: int) -> None:
        snap = suggester.snapshot()
        if state["phase"] == "waiting":
            if snap.busy:
                state["busy_frames"] += 1
            if snap.suggestion is not None:
                state["phase"], state["at"] = "shoot", i + 3
            elif time.monotonic() - state["t0"] > 120:
                state["phase"], state["at"] = "quit", i
        elif state["phase"] == "shoot" and i >= state["at"]:
            v.press("P")
            v.press("S")
            state["phase"], state["at"] = "toggle", i + 2
        elif state["phase"] == "toggle" and i >= state["at"]:
            v.press("G")
            v.press("O")  # a fresh solve of the same pose, on request
            state["phase"], state["solves"] = "again", snap.solves
        elif state["phase"] == "again":
            if snap.solves > state["solves"] or time.monotonic() - state["t0"] > 180:
                state["phase"], state["at"] = "quit", i + 2
        elif state["phase"] == "quit" and i >= state["at"]:
            v._want_screenshot = str(out / "final.png")
            v.press("ESCAPE")

    stats = viewer.run(on_frame=on_frame, screenshot=None)
    snap = suggester.snapshot()
    suggester.close()
    print(json.dumps({
        "frames": stats.frames,
        "fps": stats.fps,
        "busy_frames": state["busy_frames"],
        "solves": snap.solves,
        "error": snap.error,
        "sent": len(sent),
        "shots": sorted(p.name for p in out.glob("*.png")),
    }))


if __name__ == "__main__":
    main(Path(sys.argv[1]))
