"""Posing in the window: select, drag with IK, turn joints, pin, mirror, undo, save.

The window (:mod:`dessin.view.window`) hands its input here first through a
few hooks; the edits themselves are :mod:`dessin.model.pose_edits` and
:mod:`dessin.model.inverse_kinematics`, the same as ``dessin pose``.

Mouse (left button): click a body to select it (highlighted); drag it and it
follows the cursor by inverse kinematics, in the plane through its centre
of mass facing the camera, with the pinned bodies held. Ctrl + drag turns the
selected body's joint: sideways about its Y axis, up and down about its X
axis; Ctrl + Shift + drag sideways about its Z axis. A click on empty space
clears the selection (and a drag there orbits, as before).

Keys: K pin / unpin the selected body, M mirror the selected body's side
onto the other (Shift + M the other way; left onto right when nothing on a
side is selected), Ctrl+Z undo, Ctrl+Shift+Z (or Ctrl+Y) redo, Ctrl+S save
the pose file (atomically), D send the edited pose to the doll, R back to
the source's pose (the file's, or the doll's live one). While the pose is
edited the window shows it solid and suggests nothing until O asks (then
the suggestion starts from the edited pose); S sends a suggestion only when
it belongs to the edited pose.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from dessin.errors import UserError
from dessin.model.body import AXES, default_model
from dessin.model.inverse_kinematics import MAX_ITERATIONS, reach
from dessin.model.kinematics import forward
from dessin.model.pose import Pose
from dessin.model.pose_edits import MIRRORS, mirror, side_of
from dessin.view.drawables import Drawing
from dessin.model.mannequin import BALL, Mannequin
from dessin.view.picking import cursor_ray, pick, ray_plane

SELECTED_RGB = (1.0, 0.50, 0.08)  # the selected body: a saturated orange, far from the wood and the blues
PINNED_RGB = (0.48, 0.36, 0.78)  # pinned bodies: violet
DRAG_ITERATIONS = 8  # IK iterations a frame while dragging: a far target converges over a few frames
TURN_RAD_PER_PX = np.deg2rad(0.5)
CLICK_PX = 3.0  # a press and release closer than this is a click
HELP = "click/drag a body: move | Ctrl+drag: turn (Shift: twist) | K pin | M mirror | Ctrl+Z/Ctrl+Shift+Z undo/redo | Ctrl+S save | D send pose | R revert"


def doll_frozen_axes(doll) -> np.ndarray:
    """(18, 3) True for the joint axes a doll has no servo for: posing with the doll connected
    leaves them alone, so what is sent is what is shown."""
    model = doll.model
    frozen = np.ones((model.n_joints, 3), dtype=bool)
    for s in doll.servos:
        frozen[model.joint_index(s.joint), AXES.index(s.axis)] = False
    return frozen


@dataclass(frozen=True)
class State:
    pose: Pose | None  # None: follow the source
    pins: tuple[str, ...] = ()


@dataclass
class _Drag:
    kind: str  # "move", "turn", "twist" or "none" (a press on empty space)
    start: tuple[float, float]
    last: tuple[float, float]
    plane: tuple[np.ndarray, np.ndarray] | None = None  # point, normal of the move plane
    target: np.ndarray | None = None  # where the cursor asks the body to be
    solved: bool = True  # the pose is the reach of ``target`` (else it is solved at the next frame)
    pushed: bool = False  # the undo step of this drag is taken


@dataclass
class Posing:
    save_path: str
    mannequin: Mannequin
    state: State = field(default_factory=lambda: State(None))
    selected: int | None = None
    undo_stack: list = field(default_factory=list)
    redo_stack: list = field(default_factory=list)
    version: int = 0  # bumped on every change the picture shows
    suggest_edited: bool = False  # O pressed since the last edit
    drag: _Drag | None = None

    def __post_init__(self):
        self.model = default_model()
        self.frozen: np.ndarray | None = None  # (18, 3) axes that never move (a doll's without servos)
        self._source: Pose | None = None
        self.note: str | None = None  # how far the dragged body is from the cursor, while it is

    # ------------------------------------------------------------ the pose shown

    @property
    def editing(self) -> bool:
        return self.state.pose is not None

    def shown(self, source_pose: Pose) -> Pose:
        """The pose to show and to suggest from: the edited one, else the source's (once a frame:
        the cursor moves since the last frame are solved for here, as one reach)."""
        self._source = source_pose
        if self.drag is not None and not self.drag.solved:
            self._reach(DRAG_ITERATIONS)
        return self.state.pose if self.state.pose is not None else source_pose

    def current(self) -> Pose:
        return self.state.pose if self.state.pose is not None else self._source

    def suggesting(self) -> bool:
        """Whether the background suggestion runs and shows."""
        return not self.editing or self.suggest_edited

    def _set(self, pose: Pose | None = None, pins=None, *, push: bool = True) -> None:
        """A new state (``None``: that part unchanged), one undo step unless ``push`` is False."""
        if push:
            self._push()
        self.state = State(self.state.pose if pose is None else pose, self.state.pins if pins is None else tuple(pins))
        self.suggest_edited = False
        self.version += 1

    def _push(self) -> None:
        self.undo_stack.append(self.state)
        self.redo_stack.clear()

    def _edited_copy(self) -> Pose:
        p = self.current().copy()
        p.report = None  # an optimizer's report no longer describes an edited pose
        return p

    def undo(self) -> str:
        return self._travel(self.undo_stack, self.redo_stack, "undone", "nothing to undo")

    def redo(self) -> str:
        return self._travel(self.redo_stack, self.undo_stack, "redone", "nothing to redo")

    def _travel(self, back: list, forth: list, done: str, nothing: str) -> str:
        """Undo or redo: the state exactly as it was (the same objects, not recomputed)."""
        if not back:
            return nothing
        forth.append(self.state)
        self.state = back.pop()
        self.version += 1
        return done

    # ------------------------------------------------------------ edits

    @property
    def selected_name(self) -> str | None:
        return None if self.selected is None else self.model.body_names[self.selected]

    def toggle_pin(self) -> str:
        name = self.selected_name
        if name is None:
            return "select a body to pin (click it)"
        pins = list(self.state.pins)
        if name in pins:
            pins.remove(name)
            self._set(pins=pins)
            return f"{name} unpinned"
        self._set(pins=[*pins, name])
        return f"{name} pinned"

    def mirror(self, flip: bool) -> str:
        direction = (self.selected_name and side_of(self.selected_name)) or "left-to-right"
        if flip:
            direction = next(d for d in MIRRORS if d != direction)
        self._set(mirror(self._edited_copy(), direction, self.model))
        return f"mirrored {direction}"

    def revert(self) -> str:
        if not self.editing:
            return "showing the source's pose already"
        self._push()
        self.state = State(None, self.state.pins)
        self.version += 1
        return "back to the source's pose"

    def save(self) -> str:
        try:
            self.current().save(self.save_path, self.model)
        except (OSError, UserError) as e:
            return f"cannot save {self.save_path}: {getattr(e, 'strerror', None) or e}"
        return f"saved {self.save_path}"

    # ------------------------------------------------------------ keys

    def key(self, viewer, key: int, mods: int) -> bool:
        """A key press: True when posing handled it (the window's own keys are left alone)."""
        import glfw

        ctrl, shift = bool(mods & glfw.MOD_CONTROL), bool(mods & glfw.MOD_SHIFT)
        message = None
        if ctrl and key == glfw.KEY_Z:
            message = self.redo() if shift else self.undo()
        elif ctrl and key == glfw.KEY_Y:
            message = self.redo()
        elif ctrl and key == glfw.KEY_S:
            message = self.save()
        elif ctrl:
            return False
        elif key == glfw.KEY_K:
            message = self.toggle_pin()
        elif key == glfw.KEY_M:
            message = self.mirror(flip=shift)
        elif key == glfw.KEY_R:
            message = self.revert()
        elif key == glfw.KEY_D:
            message = self._send(viewer, self.current(), "the edited pose")
        elif key == glfw.KEY_O and self.editing and viewer.suggester is not None:
            self.suggest_edited = True  # the suggestion starts from the edited pose
            viewer.suggester.submit(self.state.pose)
            viewer.suggester.request()
            self.version += 1
            message = "suggesting from the edited pose"
        elif key == glfw.KEY_S and self.editing:
            snap = viewer.suggester.snapshot() if viewer.suggester is not None else None
            if snap is None or snap.suggestion is None or snap.input is not self.state.pose:
                message = "no suggestion for the edited pose yet: press O (D sends the pose itself)"
            else:
                message = self._send(viewer, snap.suggestion, "the suggestion")
        else:
            return False
        viewer.messages.append(message)
        return True

    @staticmethod
    def _send(viewer, pose: Pose, what: str) -> str:
        if viewer.on_send is None:
            return "no doll connected: nothing to send to"
        viewer.on_send(pose)
        return f"sent {what} to the doll"

    # ------------------------------------------------------------ mouse

    def press(self, camera, size, x: float, y: float, ctrl: bool, shift: bool) -> bool:
        """A left press at window pixel (x, y): True when posing takes the drag (else the camera orbits)."""
        pose = self.current()
        frames = forward(self.model, pose.root_position, pose.root_rotation, pose.joints)
        origin, direction = cursor_ray(camera, size, x, y)
        hit = pick(self.mannequin, frames, origin, direction)
        if hit is not None:
            if hit != self.selected:
                self.version += 1
            self.selected = hit
        if ctrl and self.selected is not None:
            self.drag = _Drag("twist" if shift else "turn", (x, y), (x, y))
            return True
        if hit is None:
            self.drag = _Drag("none", (x, y), (x, y))
            return False
        facing = camera.target - camera.eye
        self.drag = _Drag("move", (x, y), (x, y), plane=(frames.com[0, hit].copy(), facing / np.linalg.norm(facing)))
        return True

    def move(self, camera, size, x: float, y: float) -> None:
        """The cursor moved with the button down on a posing drag."""
        d = self.drag
        if d is None or d.kind == "none":
            return
        dx, dy = x - d.last[0], y - d.last[1]
        d.last = (x, y)
        if d.kind == "move":
            origin, direction = cursor_ray(camera, size, x, y)
            target = ray_plane(origin, direction, *d.plane)
            if target is not None:
                d.target, d.solved = target, False  # solved at the next frame
        else:
            self._turn(dx, dy, d.kind == "twist")

    def release(self, x: float, y: float) -> None:
        if self.drag is not None and self.drag.target is not None:
            self._reach(MAX_ITERATIONS)  # the last cursor position, solved to the end (a far one takes frames)
        d, self.drag = self.drag, None
        self.note = None
        if d is not None and d.kind == "none" and np.hypot(x - d.start[0], y - d.start[1]) < CLICK_PX:
            if self.selected is not None:
                self.selected = None
                self.version += 1

    def _begin(self) -> None:
        """The first change of a drag: one undo step for the whole drag."""
        if not self.drag.pushed:
            self.drag.pushed = True
            self._set(self._edited_copy())

    def _reach(self, iterations: int) -> None:
        name, target = self.selected_name, self.drag.target
        self.drag.solved = True
        if name in self.state.pins:
            self.note = f"{name} is pinned: K unpins it"
            return
        self._begin()
        result = reach(
            self.state.pose, name, target, pins=self.state.pins, frozen=self.frozen, model=self.model, max_iterations=iterations
        )
        self._set(result.pose, push=False)
        self.note = None if result.reached else f"{name}: {1000 * result.distance_m:.0f} mm short of the cursor"

    def _turn(self, dx: float, dy: float, twist: bool) -> None:
        self._begin()
        pose = self.state.pose.copy()
        steps = {0: dx} if twist else {2: dx, 1: dy}  # axis column (z, x, y): pixels
        if self.selected == 0:
            for axis, px in steps.items():
                pose.root_rotation[axis] += px * TURN_RAD_PER_PX
        else:
            j = self.selected - 1
            lo, hi = self.model.joint_range[j, :, 0], self.model.joint_range[j, :, 1]
            for axis, px in steps.items():
                if self.frozen is not None and self.frozen[j, axis]:
                    continue
                a = pose.joints[j, axis] + px * TURN_RAD_PER_PX
                # within the range, but never snapped into it from outside
                pose.joints[j, axis] = np.clip(a, min(lo[axis], pose.joints[j, axis]), max(hi[axis], pose.joints[j, axis]))
        self._set(pose, push=False)

    # ------------------------------------------------------------ picture

    def decorate(self, scene: Drawing, suggestion_shown: bool) -> None:
        """Colour the selected and pinned bodies of the figure that shows the edited pose.

        A figure vertex's id is its mannequin part plus one (whatever subset of the figure a
        layer draws), so each vertex's body is found from its id."""
        layer = scene.ghost if suggestion_shown else scene.solid
        if layer is None or (self.selected is None and not self.state.pins):
            return
        body, segment = self._part_bodies()
        part = layer.ids.astype(int) - 1
        figure = (part >= 0) & (part < len(body))
        of = np.where(figure, body[np.clip(part, 0, len(body) - 1)], -1)
        of[~segment[np.clip(part, 0, len(body) - 1)]] = -1  # joint balls keep their effort colours
        for name in self.state.pins:
            layer.colors[of == self.model.body_index(name), :3] = PINNED_RGB
        if self.selected is not None:
            sel = of == self.selected
            layer.colors[sel, :3] = SELECTED_RGB
            if suggestion_shown:
                layer.colors[sel, 3] = 0.75

    def _part_bodies(self) -> tuple[np.ndarray, np.ndarray]:
        """Per mannequin part: its body, and whether it is not a joint ball."""
        man = self.mannequin
        n = len(man.part_names)
        body, segment = np.full(n, -1), np.zeros(n, dtype=bool)
        body[man.part] = man.body
        segment[man.part] = man.kind != BALL
        return body, segment

    def status(self) -> str:
        parts = [self.note] if self.note else []
        if self.selected is not None:
            parts.append(f"selected {self.selected_name}")
        if self.state.pins:
            parts.append("pinned " + ", ".join(self.state.pins))
        if self.editing:
            parts.append("edited")
        return " | ".join(parts)
