"""The doll description: which servo sits in which joint, about which axis.

A doll file (TOML, ``format = "dessin.doll/1"``, see
dessin/data/dolls/reference.toml for the annotated reference) lists
``[[servo]]`` tables (id, model, joint, axis, order, direction and the
calibration fields zero_ticks and limits_deg), an optional ``[button]``
table (the button board's bus ID) and an optional ``[motion]`` table (the
safe-motion parameters). Another doll is another file, never a code change.

Conventions:
- ``axis`` is the joint-frame axis (x forward, y left, z up in the zero
  pose) that the servo's horn turns about.
- ``order`` numbers a joint's servos from the parent body outwards, so the
  joint's rotation is ``R_axis1(q1) @ R_axis2(q2) @ ...`` (moving axes).
- A servo angle ``q`` (radians inside, degrees in the file) is the signed
  rotation of the joint about ``axis``; ``direction`` (+1/-1) says whether a
  growing tick count turns it positively (right-hand rule).
- Joints without servos are fixed at 0.
"""

from __future__ import annotations

import math
import os
import tomllib
from importlib import resources
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from dessin import servo_models
from dessin.model.body import AXES, BodyModel, default_model
from dessin.errors import UserError, cannot_read
from dessin.fields import FieldReader

FORMAT = "dessin.doll/1"
AXIS_NAMES = ("x", "y", "z")

DEFAULT_MOTION = {
    "speed_cap_deg_s": 90.0,
    "min_duration_s": 0.4,
    "goal_current_ma": 350,
    "tolerance_deg": 2.0,
    "timeout_margin_s": 2.0,
}


@dataclass(frozen=True)
class Servo:
    id: int
    model: str
    joint: str
    axis: str  # "x" | "y" | "z", joint frame
    order: int  # 1 = nearest the parent body
    direction: int  # +1 | -1
    zero_ticks: int  # Present Position (single turn) in the zero pose
    limits: tuple[float, float]  # radians, joint-axis angle

    @property
    def spec(self) -> servo_models.Model:
        """The model's facts (data/dynamixel.toml)."""
        return servo_models.model(self.model)

    @property
    def model_number(self) -> int:
        return self.spec.number

    @property
    def label(self) -> str:
        """``"servo 7 (shoulder_l, X)"``: how every message names a servo."""
        return f"servo {self.id} ({self.joint}, {self.axis.upper()})"


@dataclass
class Doll:
    """A parsed, validated doll description.

    ``servos`` is in bus order (the file's order); ``chains`` maps each
    joint that has servos to its servos' indices in mechanical order.
    """

    name: str
    servos: list[Servo]
    button_id: int | None
    motion: dict
    baud_rate: int
    path: Path | None
    scale: float = 1 / 6  # the doll's lengths / the body model's
    mass_kg: float = 0.9  # the doll's total mass (gravity on the simulated doll, doll/gravity.py)
    model: BodyModel = field(default_factory=default_model, repr=False)
    raw: dict = field(default_factory=dict, repr=False)

    def __post_init__(self):
        self.chains: dict[str, list[int]] = {}
        for i, s in enumerate(self.servos):
            self.chains.setdefault(s.joint, []).append(i)
        for j, idx in self.chains.items():
            idx.sort(key=lambda i: self.servos[i].order)
        self._by_id = {s.id: s for s in self.servos}

    @property
    def ids(self) -> list[int]:
        return [s.id for s in self.servos]

    def servo(self, servo_id: int) -> Servo:
        return self._by_id[servo_id]

    def label(self, device_id: int) -> str:
        """A device named for messages: a servo with its joint, or the button board."""
        if device_id in self._by_id:
            return self._by_id[device_id].label
        if device_id == self.button_id:
            return f"button board {device_id}"
        return f"device {device_id}"

    @property
    def limits(self) -> np.ndarray:
        """(n_servos, 2) [min, max] servo angles, radians."""
        return np.array([s.limits for s in self.servos], dtype=float)

    def by_model(self) -> dict[str, list[int]]:
        """model -> the IDs of its servos, in bus order."""
        out: dict[str, list[int]] = {}
        for s in self.servos:
            out.setdefault(s.model, []).append(s.id)
        return out

    def devices(self) -> list[tuple[int, str]]:
        """(id, model) of every device, servos then the button board (for the simulator)."""
        out = [(s.id, s.model) for s in self.servos]
        if self.button_id is not None:
            out.append((self.button_id, "button"))
        return out


def reference_doll_path() -> Path:
    """The shipped reference doll (package data ``dessin/data/dolls/reference.toml``)."""
    return Path(str(resources.files("dessin").joinpath("data/dolls/reference.toml")))


def user_doll_path() -> Path:
    """The user's calibrated doll, ``$XDG_CONFIG_HOME/dessin/doll.toml`` (default
    ``~/.config/dessin/doll.toml``): where `dessin calibrate` writes by default."""
    base = os.environ.get("XDG_CONFIG_HOME") or str(Path.home() / ".config")
    return Path(base) / "dessin" / "doll.toml"


def default_doll_path() -> Path:
    """What ``--doll`` means when it is left out, for every command: the user's
    calibrated doll when there is one, else the shipped reference."""
    user = user_doll_path()
    return user if user.is_file() else reference_doll_path()


DOLL_HELP = "doll description (default: your calibrated doll, ~/.config/dessin/doll.toml, else the shipped reference)"


def load_doll(path: str | Path | None = None, model: BodyModel | None = None) -> Doll:
    """Read and validate a doll file (:func:`default_doll_path` when ``path`` is None)."""
    path = Path(path) if path is not None else default_doll_path()
    where = str(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise UserError("no such doll file; pass --doll FILE (or leave it out for the reference doll)", where=where) from None
    except (OSError, UnicodeDecodeError) as e:
        raise UserError(cannot_read(e), where=where) from None
    except tomllib.TOMLDecodeError as e:
        raise UserError(f"not valid TOML ({e})", where=where) from None
    return doll_from_dict(data, where=where, model=model, path=path)


def doll_from_dict(data: dict, *, where: str = "doll", model: BodyModel | None = None, path: Path | None = None) -> Doll:
    return _Reader(where, model or default_model()).doll(data, path)


class _Reader(FieldReader):
    """Validates one doll document; every error names the file, the servo and the field."""

    def __init__(self, where: str, model: BodyModel):
        super().__init__(where)
        self.model = model

    def doll(self, data: dict, path: Path | None) -> Doll:
        fmt = data.get("format", FORMAT)
        if fmt != FORMAT:
            raise self.fail("format", f"expected {FORMAT!r}, got {fmt!r}")
        raw_servos = data.get("servo")
        if not isinstance(raw_servos, list) or not raw_servos or not all(isinstance(s, dict) for s in raw_servos):
            raise self.fail("servo", "expected one or more [[servo]] tables")
        servos = [self.servo(s, f"servo[{i}]") for i, s in enumerate(raw_servos)]
        self.check_unique(servos)
        button_id = None
        if "button" in data:
            if not isinstance(data["button"], dict):
                raise self.fail("button", "expected a table with 'id'")
            button_id = self.integer(data["button"].get("id"), "button.id", 0, 252)
            if button_id in {s.id for s in servos}:
                raise self.fail("button.id", f"ID {button_id} is also a servo's ID")
        motion = dict(DEFAULT_MOTION)
        raw_motion = data.get("motion", {})
        if not isinstance(raw_motion, dict):
            raise self.fail("motion", "expected a table")
        for key, value in raw_motion.items():
            if key not in DEFAULT_MOTION:
                raise self.fail(f"motion.{key}", f"unknown setting; settings are {', '.join(DEFAULT_MOTION)}")
            self.number(value, f"motion.{key}", positive=True)
            motion[key] = value  # as written (an integer stays one when calibration rewrites the file)
        baud = data.get("baud_rate", 1_000_000)
        if baud not in servo_models.baud_rates():
            raise self.fail("baud_rate", f"unsupported baud rate {baud!r}; use one of {', '.join(map(str, servo_models.baud_rates()))}")
        return Doll(
            name=str(data.get("name", path.stem if path else "doll")),
            servos=servos,
            button_id=button_id,
            motion=motion,
            baud_rate=baud,
            path=path,
            scale=self.number(data.get("scale", 1 / 6), "scale", positive=True),
            mass_kg=self.number(data.get("mass_kg", 0.9), "mass_kg", positive=True),
            model=self.model,
            raw=data,
        )

    def servo(self, s: dict, f: str) -> Servo:
        sid = self.integer(s.get("id"), f"{f}.id", 0, 252)
        f = f"servo id {sid}"
        model = self.name(s.get("model"), f"{f}.model", servo_models.servo_names(), "model")
        joint = self.name(s.get("joint"), f"{f}.joint", self.model.joint_names, "joint")
        axis = s.get("axis")
        if axis not in AXIS_NAMES:
            raise self.fail(f"{f}.axis", f"expected \"x\", \"y\" or \"z\", got {axis!r}")
        order = self.integer(s.get("order", 1), f"{f}.order", 1, 3)
        direction = s.get("direction", 1)
        if direction not in (1, -1) or isinstance(direction, bool):
            raise self.fail(f"{f}.direction", f"expected 1 or -1, got {direction!r}")
        turn = servo_models.model(model).ticks_per_turn
        zero = self.integer(s.get("zero_ticks", turn // 2), f"{f}.zero_ticks", 0, turn - 1)
        limits = s.get("limits_deg")
        if limits is None:
            j = self.model.joint_index(joint)
            lo, hi = np.rad2deg(self.model.joint_range[j, AXES.index(axis)])
            limits = [max(lo, -170.0), min(hi, 170.0)]
        limits = self.vector(limits, f"{f}.limits_deg", 2)
        if not (-180.0 < limits[0] <= limits[1] < 180.0):
            raise self.fail(f"{f}.limits_deg", f"need -180 < min <= max < 180 degrees, got {limits.tolist()}")
        return Servo(sid, model, joint, axis, order, int(direction), zero, (math.radians(float(limits[0])), math.radians(float(limits[1]))))

    def check_unique(self, servos: list[Servo]) -> None:
        """One servo per ID, per (joint, axis) and per (joint, order)."""
        rules = (
            (lambda s: s.id, lambda o, s: (
                f"servo id {s.id}", f"ID {s.id} is repeated ({o.joint} {o.axis} and {s.joint} {s.axis}); every servo needs its own ID")),
            (lambda s: (s.joint, s.axis), lambda o, s: (
                f"servo id {s.id}", f"joint {s.joint} has two servos on axis {s.axis} (IDs {o.id} and {s.id}); give each axis at most one servo")),
            (lambda s: (s.joint, s.order), lambda o, s: (
                f"servo id {s.id}.order", f"joint {s.joint}: servos {o.id} and {s.id} both have order {s.order}; number them 1, 2, 3 from the body outwards")),
        )
        seen: list[dict] = [{} for _ in rules]
        for s in servos:
            for (key, message), taken in zip(rules, seen):
                if key(s) in taken:
                    raise self.fail(*message(taken[key(s)], s))
                taken[key(s)] = s
