"""``dessin view``: the live 3D window (glfw + moderngl).

Each frame: ask the pose source for the current pose, hand it to the
background suggester, build the scene (input pose ghosted under the latest
suggestion, contact forces, balance, effort colours), draw it. Nothing in
the frame loop waits for the optimizer or the bus.

Mouse: left drag orbits, right (or middle, or shift + left) drag pans, the
wheel zooms. Keys: O optimize now (from scratch), A the next of K alternative
suggestions of the current input (found at the first press, in the solver
process; the second is shown first, the first being the live suggestion's
minimum), S send the suggestion shown to the doll (the ``on_send`` callable),
G toggle the ghost, P screenshot (PNG in the
current folder), T toggle shaded / outline, C next camera view, F re-frame,
Esc or Q quit. Posing (select, drag with IK, turn, pin, mirror, undo, save,
send the edited pose): :mod:`dessin.view.posing`, which gets the input first.

On a software renderer (llvmpipe) the frame adapts to the 30 fps budget by
dropping the edge smoothing pass; the window also uses the mannequin's
coarser ``live`` level of detail (vertex work dominates there).

For tests and benchmarks ``run(frames=N, screenshot=FILE)`` draws N frames and
returns, saving the last one; it works under ``xvfb-run`` (Mesa llvmpipe).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from dessin.view import camera as cameras
from dessin.view import png
from dessin.view.drawables import Drawing, build_drawing
from dessin.model.mannequin import default_mannequin
from dessin.view.posing import HELP, Posing
from dessin.errors import UserError
from dessin.model.pose import Pose
from dessin.view.render import Renderer

REFRAME_M = 0.25  # the figures' box moving this far re-frames an untouched camera
VIEW_ORDER = ("three-quarter", "front", "side", "back", "top")


@dataclass
class Orbit:
    target: np.ndarray
    yaw: float
    pitch: float
    distance: float

    @classmethod
    def from_camera(cls, cam: cameras.Camera) -> "Orbit":
        d = cam.eye - cam.target
        dist = float(np.linalg.norm(d))
        return cls(cam.target.copy(), float(np.arctan2(d[1], d[0])), float(np.arcsin(np.clip(d[2] / dist, -1, 1))), dist)

    def camera(self) -> cameras.Camera:
        return cameras.orbit(self.target, self.yaw, np.clip(self.pitch, -1.45, 1.45), self.distance)

    def pan(self, dx: float, dy: float) -> None:
        view = self.camera().view()
        right, up = view[0, :3], view[1, :3]
        self.target = self.target + (-dx * right + dy * up) * self.distance * 0.0012


@dataclass
class Stats:
    frames: int = 0
    seconds: float = 0.0
    frame_times: list = field(default_factory=list)

    @property
    def fps(self) -> float:
        return self.frames / self.seconds if self.seconds > 0 else 0.0


class Viewer:
    def __init__(
        self,
        source: Callable[[], Pose],
        *,
        suggester=None,
        on_send: Callable[[Pose], None] | None = None,
        size=(1280, 720),
        style: str = "shaded",
        view: str = "three-quarter",
        visible: bool = True,
        vsync: bool = True,
        title: str = "dessin",
        adaptive: bool = True,
        fps: float = 30.0,
        save_path: str = "dessin-pose.json",
        alternatives: int = 3,
    ):
        self.source = source
        self.suggester = suggester
        self.on_send = on_send
        self.size = size
        self.style = style
        self.view = view
        self.visible = visible
        self.vsync = vsync
        self.title = title
        self.adaptive = adaptive
        self.frame_budget = 1.0 / fps
        self.scale = 1.0  # render resolution / window resolution
        self.smooth = True  # the edge smoothing pass
        self._recent: list[float] = []
        self.ghost = True
        self.mannequin = default_mannequin("live")
        self.screenshot_dir = "."  # where the P key saves
        self.window = None
        self.on_frame = None
        self.orbit: Orbit | None = None
        self._fitted = None
        self._user_camera = False
        self.messages: list[str] = []
        self._scene_key = None
        self._scene: Drawing | None = None
        self._drag = None
        self._last_cursor = (0.0, 0.0)
        self._want_screenshot: str | None = None
        self.posing = Posing(save_path, self.mannequin)
        self.alternatives_k = alternatives
        self.alternative: int | None = None  # the alternative the A key last chose (0 = the best)
        self._input: Pose | None = None  # the input pose of the last frame

    # ------------------------------------------------------------ scene

    def current_scene(self) -> Drawing:
        pose = self.posing.shown(self.source())
        snap = None
        if self.suggester is not None and self.posing.suggesting():
            self.suggester.submit(pose)
            snap = self.suggester.snapshot()
            if self.posing.editing and snap.input is not pose:
                snap = None  # a suggestion of an earlier pose: the edited one is shown alone
        self._input = pose
        suggestion = snap.suggestion if snap is not None else None
        statics = snap.statics if snap is not None else None
        shown = self.shown_alternative(snap)
        if shown is not None:
            suggestion, statics = snap.alternatives[shown]
        if snap is not None and suggestion is None and snap.statics_of_input is not pose:
            statics = None if snap.statics_of_input is None else statics  # the input's own, maybe a frame old
        key = (id(pose), id(suggestion), id(statics), self.ghost, self.posing.version)
        if key != self._scene_key:
            self._scene = build_drawing(pose, suggestion, statics=statics, ghost=self.ghost, mannequin=self.mannequin)
            self.posing.decorate(self._scene, suggestion_shown=suggestion is not None)
            self._scene_key = key
            self._keep = (pose, suggestion, statics)  # ids stay valid while we hold them
        return self._scene

    def fit(self, scene: Drawing, fb_size) -> None:
        from dessin.view.picture import camera_for

        self.orbit = Orbit.from_camera(camera_for(scene, self.view, fb_size, look_around=False))
        self._fitted = scene.bounds.copy()
        self._user_camera = False

    def _drifted(self, scene: Drawing) -> bool:
        """Re-frame when the figures moved well out of the framed box, unless the user
        has placed the camera themselves (dragged or zoomed since the last framing)."""
        if self._user_camera or self._fitted is None:
            return False
        return bool(np.max(np.abs(scene.bounds - self._fitted)) > REFRAME_M)

    # ------------------------------------------------------------ input

    def _on_key(self, window, key, scancode, action, mods):
        import glfw

        if action != glfw.PRESS or self.posing.key(self, key, mods):
            return
        if key in (glfw.KEY_ESCAPE, glfw.KEY_Q):
            glfw.set_window_should_close(window, True)
        elif key == glfw.KEY_G:
            self.ghost = not self.ghost
        elif key == glfw.KEY_O and self.suggester is not None:
            self.suggester.request()
        elif key == glfw.KEY_A and self.suggester is not None:
            self.step_alternative()
        elif key == glfw.KEY_S:
            self.send()
        elif key == glfw.KEY_P:
            self._want_screenshot = str(Path(self.screenshot_dir) / time.strftime("dessin-%Y%m%d-%H%M%S.png"))
        elif key == glfw.KEY_T:
            self.style = "outline" if self.style == "shaded" else "shaded"
        elif key == glfw.KEY_C:
            self.view = VIEW_ORDER[(VIEW_ORDER.index(self.view) + 1) % len(VIEW_ORDER)] if self.view in VIEW_ORDER else VIEW_ORDER[0]
            self.orbit = None
        elif key == glfw.KEY_F:
            self.orbit = None

    def press(self, key_name: str) -> None:
        """Act as if a key were pressed (``"G"``, ``"O"``, ``"ESCAPE"``...): scripted tests."""
        import glfw

        self._on_key(self.window, getattr(glfw, f"KEY_{key_name}"), 0, glfw.PRESS, 0)

    def _alternatives_current(self, snap) -> bool:
        """Whether the snapshot's alternatives (maybe none) were found for the current input."""
        from dessin.view.live_suggestion import changed

        return snap is not None and snap.alternatives_input is not None and not changed(
            snap.alternatives_input, self._input, self.suggester.tolerance)

    def shown_alternative(self, snap) -> int | None:
        """The index of the alternative shown, if the A key chose one and the alternatives
        found are of the current input (a moved input goes back to the live suggestion)."""
        if self.alternative is None or not self._alternatives_current(snap) or not snap.alternatives:
            return None
        return min(self.alternative, len(snap.alternatives) - 1)

    def step_alternative(self) -> None:
        """The A key: the next alternative of the current input, found at the first press."""
        snap = self.suggester.snapshot()
        if not self._alternatives_current(snap):
            self.suggester.ask_alternatives(self.alternatives_k)
            self.alternative = 1  # the best is the live suggestion's minimum: show the next
        elif snap.alternatives:
            self.alternative = ((self.shown_alternative(snap) or 0) + 1) % len(snap.alternatives)

    def suggestion_shown(self) -> Pose | None:
        """The suggestion drawn: the alternative the A key chose, else the live one."""
        snap = self.suggester.snapshot() if self.suggester is not None else None
        shown = self.shown_alternative(snap)
        if shown is not None:
            return snap.alternatives[shown][0]
        return snap.suggestion if snap is not None else None

    def send(self) -> None:
        """The S key: hand the suggestion shown (or, without one, the pose) to ``on_send``."""
        suggestion = self.suggestion_shown()
        pose = suggestion if suggestion is not None else self.source()
        if self.on_send is None:
            self.messages.append("no doll connected: nothing to send to")
            return
        self.on_send(pose)
        self.messages.append("sent to the doll")

    def _on_button(self, window, button, action, mods):
        import glfw

        if action == glfw.PRESS:
            pan = button in (glfw.MOUSE_BUTTON_RIGHT, glfw.MOUSE_BUTTON_MIDDLE) or mods & glfw.MOD_SHIFT
            self._drag = "pan" if pan else "orbit"
            self._last_cursor = glfw.get_cursor_pos(window)
            ctrl, shift = bool(mods & glfw.MOD_CONTROL), bool(mods & glfw.MOD_SHIFT)
            if button == glfw.MOUSE_BUTTON_LEFT and (ctrl or not shift) and self.orbit is not None:
                size = glfw.get_window_size(window)
                if self.posing.press(self.orbit.camera(), size, *self._last_cursor, ctrl, shift):
                    self._drag = "pose"
                    self._user_camera = True  # no re-framing under the user's hand
        else:
            self.posing.release(*self._last_cursor)
            self._drag = None

    def _on_cursor(self, window, x, y):
        import glfw

        dx, dy = x - self._last_cursor[0], y - self._last_cursor[1]
        self._last_cursor = (x, y)
        if self._drag == "pose":
            self.posing.move(self.orbit.camera(), glfw.get_window_size(window), x, y)
            return
        if self.orbit is None or self._drag is None:
            return
        self._user_camera = True
        if self._drag == "orbit":
            self.orbit.yaw -= dx * 0.008
            self.orbit.pitch = float(np.clip(self.orbit.pitch + dy * 0.008, -1.45, 1.45))
        else:
            self.orbit.pan(dx, dy)

    def _on_scroll(self, window, dx, dy):
        if self.orbit is not None:
            self._user_camera = True
            self.orbit.distance = float(np.clip(self.orbit.distance * 0.9**dy, 0.3, 30.0))

    # ------------------------------------------------------------ loop

    def run(self, frames: int | None = None, screenshot: str | None = None, on_frame=None) -> Stats:
        """Open the window and draw until it closes (or ``frames`` frames; the last saved to
        ``screenshot``). ``on_frame(viewer, index)`` runs before each frame (scripted tests)."""
        import glfw
        import moderngl

        glfw.ERROR_REPORTING = "ignore"  # no display: the one line below says it, not GLFW's warning too
        ok = glfw.init()
        glfw.ERROR_REPORTING = "warn"
        if not ok:
            raise UserError("cannot open a window: no display (run under xvfb-run, or use 'dessin render' for pictures)")
        try:
            glfw.window_hint(glfw.CONTEXT_VERSION_MAJOR, 3)
            glfw.window_hint(glfw.CONTEXT_VERSION_MINOR, 3)
            glfw.window_hint(glfw.OPENGL_PROFILE, glfw.OPENGL_CORE_PROFILE)
            glfw.window_hint(glfw.OPENGL_FORWARD_COMPAT, True)
            glfw.window_hint(glfw.VISIBLE, self.visible)
            window = glfw.create_window(self.size[0], self.size[1], self.title, None, None)
            if not window:
                raise UserError("cannot open a window: no OpenGL 3.3 context from the display")
            glfw.make_context_current(window)
            glfw.swap_interval(1 if self.vsync else 0)
            for setter, cb in (
                (glfw.set_key_callback, self._on_key),
                (glfw.set_mouse_button_callback, self._on_button),
                (glfw.set_cursor_pos_callback, self._on_cursor),
                (glfw.set_scroll_callback, self._on_scroll),
            ):
                setter(window, cb)
            ctx = moderngl.create_context()
            renderer = Renderer(ctx)
            self.window = window
            self.on_frame = on_frame
            return self._loop(glfw, window, ctx, renderer, frames, screenshot)
        finally:
            glfw.terminate()

    def _loop(self, glfw, window, ctx, renderer, frames, screenshot) -> Stats:
        stats = Stats()
        start = last_title = time.perf_counter()
        while not glfw.window_should_close(window):
            t0 = time.perf_counter()
            if self.on_frame is not None:
                self.on_frame(self, stats.frames)
            fb = glfw.get_framebuffer_size(window)
            scene = self.current_scene()
            if self.orbit is None or self._drifted(scene):
                self.fit(scene, fb)
            renderer.present(scene, self.orbit.camera(), ctx.screen, fb, self.style, self.scale, self.smooth)
            last = frames is not None and stats.frames + 1 >= frames
            if self._want_screenshot:
                self._save(ctx, fb, self._want_screenshot)
                self._want_screenshot = None
            if last and screenshot:
                self._save(ctx, fb, screenshot, required=True)
            glfw.swap_buffers(window)
            glfw.poll_events()
            stats.frames += 1
            stats.frame_times.append(time.perf_counter() - t0)
            self._adapt(stats.frame_times[-1])
            now = time.perf_counter()
            if now - last_title > 1.0:
                glfw.set_window_title(window, self._title(stats, now - start))
                last_title = now
            if last:
                break
        stats.seconds = time.perf_counter() - start
        return stats

    def _adapt(self, frame_s: float) -> None:
        """Keep frames within the budget on a software renderer (llvmpipe): drop the edge
        smoothing pass when frames run long, bring it back when there is room. (Lowering the
        render resolution does not pay there: scaling the picture up costs a full-window
        textured pass, as much as it saves; ``scale`` stays a manual setting.)"""
        if not self.adaptive:
            return
        self._recent.append(frame_s)
        if len(self._recent) < 5:
            return
        t = sorted(self._recent)[2]
        self._recent.clear()
        if t > self.frame_budget * 1.05:
            self.smooth = False
        elif t < self.frame_budget * 0.45:
            self.smooth = True

    def _title(self, stats: Stats, elapsed: float) -> str:
        parts = [self.title, f"{stats.frames / elapsed:.0f} fps"]
        if self.suggester is not None:
            snap = self.suggester.snapshot()
            if snap.busy:
                parts.append("suggesting...")
            elif snap.seconds is not None:
                parts.append(f"suggestion in {snap.seconds:.1f} s")
            if snap.error:
                parts.append(snap.error)
            alternative = self.alternative_status(snap)
            if alternative:
                parts.append(alternative)
        status = self.posing.status()
        if status:
            parts.append(status)
        if self.messages:
            parts.append(self.messages[-1])
        return " | ".join([*parts, HELP, "A next alternative | S send suggestion"])

    def alternative_status(self, snap) -> str | None:
        """The title's words for the A key: which alternative is shown, or that they are being found."""
        if self.alternative is None:
            return None
        shown = self.shown_alternative(snap)
        if shown is None:
            if self._alternatives_current(snap) and not snap.busy:
                return "no valid alternative of this pose"
            return "finding alternatives..." if snap.busy else None
        pose = snap.alternatives[shown][0]
        return f"alternative {shown + 1} of {len(snap.alternatives)}, objective {pose.report['objective_after']:.1f}"

    def _save(self, ctx, fb, path: str, required: bool = False) -> None:
        raw = ctx.screen.read(viewport=(0, 0, fb[0], fb[1]), components=3, alignment=1)
        img = np.frombuffer(raw, dtype=np.uint8).reshape(fb[1], fb[0], 3)[::-1]
        try:
            png.write(path, img)
        except OSError as e:
            if required:  # --screenshot: the run's result
                raise UserError(f"cannot write: {e.strerror or e}", where=path) from None
            self.messages.append(f"cannot save {path}: {e.strerror or e}")
            return
        self.messages.append(f"saved {path}")
