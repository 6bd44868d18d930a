"""Run by test_posing.py under xvfb-run: posing in the real glfw window, by synthetic input.

Every mouse move, press and key goes through the callbacks GLFW itself calls
(``Viewer._on_cursor``, ``_on_button``, ``_on_key``); before a press the
cursor is also warped there (``glfw.set_cursor_pos``: a press reads the
cursor's position from GLFW). Only there: GLFW ignores the motion event of
the last warp only, and an earlier warp's event would come back as a move. One step of the script per frame, so every edit is drawn
before the next. Prints a JSON summary on stdout.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import glfw
import numpy as np

from dessin.model.body import default_model
from dessin.model.kinematics import forward
from dessin.view.live_suggestion import LiveSuggester, default_optimize
from dessin.view.picking import cursor_ray, project
from dessin.view.pose_source import StaticSource
from dessin.view.window import Viewer

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from view.conftest import standing  # noqa: E402

MODEL = default_model()


def frames_of(pose):
    return forward(MODEL, pose.root_position, pose.root_rotation, pose.joints)


def com(pose, body):
    return frames_of(pose).com[0, MODEL.body_index(body)]


def ray_distance(origin, direction, point) -> float:
    d = np.asarray(point) - origin
    return float(np.linalg.norm(d - (d @ direction) * direction))


def angles(pose) -> list:
    return [pose.root_position.tolist(), pose.root_rotation.tolist(), pose.joints.tolist()]


class Script:
    def __init__(self, out: Path):
        self.out = out
        self.link = None
        self.sent = []
        self.result: dict = {}
        start = standing(shoulder_l=(0, 10, -20), elbow_l=(0, 0, -40))
        self.suggester = LiveSuggester(default_optimize, auto=False)
        self.viewer = Viewer(StaticSource(start), suggester=self.suggester, on_send=self.sent.append,
                             size=(640, 480), vsync=False, save_path=str(out / "edited.json"))
        self.viewer.screenshot_dir = str(out)
        self.steps = iter(self.plan())

    # ------------------------------------------------------------ input, as GLFW delivers it

    def cursor(self, x, y, warp=False):
        if warp:
            glfw.set_cursor_pos(self.viewer.window, x, y)
        self.viewer._on_cursor(self.viewer.window, x, y)

    def button(self, action, mods=0):
        self.viewer._on_button(self.viewer.window, glfw.MOUSE_BUTTON_LEFT, action, mods)

    def key(self, key, mods=0):
        self.viewer._on_key(self.viewer.window, key, 0, glfw.PRESS, mods)

    def screen_of(self, body):
        """The window pixel of the body's centre of mass (whole pixels, as a warped X11 cursor reads back)."""
        v = self.viewer
        x, y = project(v.orbit.camera(), glfw.get_window_size(v.window), com(v.posing.current(), body))
        return float(round(x)), float(round(y))

    def drag(self, body, dx, dy, mods=0, steps=8):
        """Press on ``body``, move by (dx, dy) pixels in ``steps`` cursor events (two a frame),
        release; returns the last cursor ray. ``self.during`` keeps the pose each frame showed."""
        x, y = self.screen_of(body)
        self.cursor(x, y, warp=True)
        self.button(glfw.PRESS, mods)
        self.during = []
        for k in range(1, steps + 1):
            self.cursor(x + dx * k / steps, y + dy * k / steps)
            if k % 2 == 0:
                yield
                self.during.append(self.viewer.posing.current())
        self.button(glfw.RELEASE, mods)
        v = self.viewer
        return cursor_ray(v.orbit.camera(), glfw.get_window_size(v.window), x + dx, y + dy)

    def click(self, x, y):
        self.cursor(x, y, warp=True)
        self.button(glfw.PRESS)
        self.button(glfw.RELEASE)

    def shot(self, name):
        self.viewer._want_screenshot = str(self.out / name)

    # ------------------------------------------------------------ the session

    def plan(self):
        v, r = self.viewer, self.result
        yield  # the first frame frames the camera
        before = v.posing.current()
        r["plain_shot"] = "plain.png"
        self.shot("plain.png")
        yield
        # select by a click on the hand, then drag it
        self.click(*self.screen_of("hand_l"))
        r["selected_by_click"] = v.posing.selected_name
        self.shot("selected.png")
        yield
        hand0 = com(before, "hand_l")
        origin, direction = yield from self.drag("hand_l", 70, -60)
        dragged = v.posing.current()
        r["ray_before_m"] = ray_distance(origin, direction, hand0)
        r["ray_after_m"] = ray_distance(origin, direction, com(dragged, "hand_l"))
        r["hand_path_m"] = [float(np.linalg.norm(com(p, "hand_l") - hand0)) for p in self.during]
        r["feet_moved_m"] = float(np.linalg.norm(com(dragged, "foot_l") - com(before, "foot_l")))
        yield
        self.key(glfw.KEY_Z, glfw.MOD_CONTROL)
        r["undo_exact"] = angles(v.posing.current()) == angles(before)
        r["undo_is_source"] = v.posing.current() is before
        yield
        self.key(glfw.KEY_Z, glfw.MOD_CONTROL | glfw.MOD_SHIFT)
        r["redo_exact"] = angles(v.posing.current()) == angles(dragged)
        yield
        # pin both feet (click each, K), unpin and pin again the left one
        for foot in ("foot_l", "foot_r"):
            self.click(*self.screen_of(foot))
            self.key(glfw.KEY_K)
        r["pins_after_two"] = list(v.posing.state.pins)
        self.key(glfw.KEY_K)
        r["pins_after_unpin"] = list(v.posing.state.pins)
        self.key(glfw.KEY_K)
        self.shot("pinned.png")
        yield
        pinned_start = v.posing.current()
        origin, direction = yield from self.drag("hand_l", -40, -50)
        moved = v.posing.current()
        r["pinned_ray_before_m"] = ray_distance(origin, direction, com(pinned_start, "hand_l"))
        r["pinned_ray_after_m"] = ray_distance(origin, direction, com(moved, "hand_l"))
        f0, f1 = frames_of(pinned_start), frames_of(moved)
        feet = [MODEL.body_index(f) for f in ("foot_l", "foot_r")]
        r["pinned_feet_shift_m"] = float(np.max(np.linalg.norm(f1.origin[0, feet] - f0.origin[0, feet], axis=-1)))
        r["pinned_feet_turn_deg"] = float(max(
            np.rad2deg(np.arccos(np.clip((np.trace(f1.rotation[0, i] @ f0.rotation[0, i].T) - 1) / 2, -1, 1))) for i in feet
        ))
        r["pelvis_moved_m"] = float(np.linalg.norm(moved.root_position - pinned_start.root_position))
        yield
        # Ctrl + drag on the forearm turns the elbow (sideways: its Y axis)
        elbow = MODEL.joint_index("elbow_l")
        y0 = float(v.posing.current().joints[elbow, 2])
        yield from self.drag("forearm_l", 30, 0, mods=glfw.MOD_CONTROL)
        r["elbow_turn_deg"] = float(np.rad2deg(v.posing.current().joints[elbow, 2] - y0))
        r["elbow_locked_x"] = float(v.posing.current().joints[elbow, 1])
        # up and down about X; Ctrl + Shift sideways about Z (the twist)
        hip = MODEL.joint_index("hip_r")
        h0 = v.posing.current().joints[hip].copy()
        yield from self.drag("thigh_r", 0, -20, mods=glfw.MOD_CONTROL)
        h1 = v.posing.current().joints[hip].copy()
        yield from self.drag("thigh_r", 20, 0, mods=glfw.MOD_CONTROL | glfw.MOD_SHIFT)
        h2 = v.posing.current().joints[hip].copy()
        r["hip_turns_deg"] = [np.rad2deg(h1 - h0).tolist(), np.rad2deg(h2 - h1).tolist()]
        yield
        # M with a left body selected (a click on the forearm): the left side onto the right
        self.click(*self.screen_of("forearm_l"))
        r["selected_before_mirror"] = v.posing.selected_name
        before_mirror = v.posing.current()
        self.key(glfw.KEY_M)
        p = v.posing.current()
        left = [MODEL.joint_index(n) for n in MODEL.joint_names if n.endswith("_l")]
        right = [MODEL.joint_index(n[:-2] + "_r") for n in MODEL.joint_names if n.endswith("_l")]
        r["mirror_exact"] = bool(np.array_equal(p.joints[right], p.joints[left] * np.array([-1.0, -1.0, 1.0])))
        r["mirror_kept_left"] = bool(np.array_equal(p.joints[left], before_mirror.joints[left]))
        r["mirrored_shoulder_r_deg"] = np.rad2deg(p.joints[MODEL.joint_index("shoulder_r")]).tolist()
        yield
        self.key(glfw.KEY_S, glfw.MOD_CONTROL)
        r["saved"] = angles(v.posing.current())
        self.key(glfw.KEY_D)
        r["sent_is_edited"] = len(self.sent) == 1 and self.sent[0] is v.posing.current()
        self.key(glfw.KEY_S)  # no suggestion for the edited pose yet: nothing sent
        r["sent_after_s"] = len(self.sent)
        self.key(glfw.KEY_O)
        yield
        for _ in range(1500):  # the suggestion of the edited pose (the real optimizer, in its process)
            snap = self.suggester.snapshot()
            if snap.suggestion is not None and snap.input is v.posing.current():
                break
            yield
        r["suggested_from_edited"] = snap.input is v.posing.current() and snap.suggestion is not None
        # a click on empty space clears the selection
        self.click(5, 5)
        r["selected_after_empty_click"] = v.posing.selected_name
        r["title"] = v._title(type("S", (), {"frames": 1})(), 1.0)
        self.shot("final.png")
        yield
        yield
        self.key(glfw.KEY_ESCAPE)

    def on_frame(self, viewer, i):
        next(self.steps, None)


class DollScript(Script):
    """The simulated doll as the source (over its pty, the real dynamixel-sdk): drag its
    hand in the window, D sends the edited pose, the doll goes there."""

    def __init__(self, out: Path):
        from dessin.doll.live_link import connect_sim
        from dessin.view.posing import doll_frozen_axes

        self.out, self.sent, self.result = out, [], {}
        self.link = connect_sim(None)
        self.suggester = None
        self.viewer = Viewer(self.link.read_pose, on_send=self.link.send, size=(640, 480), vsync=False)
        self.viewer.posing.frozen = doll_frozen_axes(self.link.doll)
        self.steps = iter(self.plan())

    def plan(self):
        import time

        v, r = self.viewer, self.result
        yield
        before = v.posing.current()
        origin, direction = yield from self.drag("hand_l", 60, -70)
        edited = v.posing.current()
        r["ray_after_m"] = ray_distance(origin, direction, com(edited, "hand_l"))
        fixed = [MODEL.joint_index(n) for n in ("sternoclavicular_l", "wrist_l")]
        r["servoless_unchanged"] = bool(np.array_equal(edited.joints[fixed], before.joints[fixed]))
        r["edited_moved_deg"] = float(np.rad2deg(np.abs(edited.joints - before.joints).max()))
        self.key(glfw.KEY_D)
        yield
        end = time.monotonic() + 60
        while (self.link.moving or self.link.error) and time.monotonic() < end:
            yield
        time.sleep(0.1)
        yield
        arrived = self.link.read_pose()
        axes = ~v.posing.frozen
        r["doll_error"] = self.link.error
        r["doll_vs_edited_deg"] = float(np.rad2deg(np.abs(arrived.joints - edited.joints)[axes].max()))
        self.key(glfw.KEY_ESCAPE)


def main(out: Path, mode: str) -> None:
    s = DollScript(out) if mode == "doll" else Script(out)
    try:
        stats = s.viewer.run(on_frame=s.on_frame)
    finally:
        if s.suggester is not None:
            s.suggester.close()
        if s.link is not None:
            s.link.close()
    print(json.dumps({"frames": stats.frames, **s.result}))


if __name__ == "__main__":
    main(Path(sys.argv[1]), sys.argv[2] if len(sys.argv) > 2 else "file")
