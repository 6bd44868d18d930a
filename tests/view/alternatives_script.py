"""Run by test_window.py under xvfb-run: the A key steps through pose2's alternatives.

The real window shows pose2 and its live suggestion (the real optimizer in its solver
process); A asks for 2 alternatives and shows the second when they come, S sends it, A
again goes back to the first. Prints, as JSON, the joints of the suggestion drawn at each
step (the scene's), the title's words, the sent pose's joints and the alternatives found.
"""

from __future__ import annotations

import json
import time

from dessin.model.pose import load_pose
from dessin.view.live_suggestion import LiveSuggester, default_optimize
from dessin.view.pose_source import StaticSource
from dessin.view.window import Viewer


def main() -> None:
    suggester = LiveSuggester(default_optimize)
    sent = []
    viewer = Viewer(StaticSource(load_pose("pose2")), suggester=suggester, on_send=sent.append, size=(480, 320),
                    vsync=False, alternatives=2)
    state = {"phase": "live", "t0": time.monotonic(), "drawn": {}, "titles": {}}

    def record(v: Viewer, name: str) -> None:
        state["drawn"][name] = v._keep[1].joints.tolist()  # the suggestion of the scene last drawn
        state["titles"][name] = v.alternative_status(suggester.snapshot())

    def on_frame(v: Viewer, i: int) -> None:
        snap = suggester.snapshot()
        phase = state["phase"]
        if time.monotonic() - state["t0"] > 300:
            v.press("ESCAPE")
        elif phase == "live" and i > 0 and v._keep[1] is not None and not snap.busy:
            record(v, "live")
            v.press("A")
            state["phase"] = "finding"
        elif phase == "finding" and snap.alternatives and not snap.busy:
            state["phase"] = "second"  # drawn at this frame: recorded at the next
        elif phase == "second":
            record(v, "second")
            v.press("S")
            v.press("A")
            state["phase"] = "back"
        elif phase == "back":
            record(v, "back")
            v.press("ESCAPE")

    viewer.run(on_frame=on_frame)
    snap = suggester.snapshot()
    suggester.close()
    print(json.dumps({
        **state,
        "error": snap.error,
        "sent": [p.joints.tolist() for p in sent],
        "alternatives": [p.joints.tolist() for p, _ in snap.alternatives],
        "objectives": [p.report["objective_after"] for p, _ in snap.alternatives],
    }))


if __name__ == "__main__":
    main()
