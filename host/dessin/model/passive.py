"""Passive joint resistance: the paper's Eqs. 7-8, batched.

For every joint and axis the torque the joint must *add* to counter its
passive structures (tendons, ligaments, capsule) near the ends of its range:

    tau_hat(theta) = exp(k1 (theta - k2)) - exp(k3 (k4 - theta))      (Eq. 7)

theta in radians about the model's own axes, tau_hat in N m. It is positive
near the upper end of an axis (the tissue pushes the joint back down, so the
joint must push up to stay) and negative near the lower end. A joint's whole
effort is ``torque + tau_hat`` (docs/DESIGN.md, "Statics output").

Arrays follow the model's joint order and the ZXY column order ``(z, x, y)``
(the paper's Eq. 8 lists x, y, z; ours are z, x, y). Coefficients come from
``data/body.toml`` ``[passive]``, which cites its sources; this module only
resolves fallbacks and the left/right mirror and evaluates the formula.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dessin.model import sides
from dessin.model.body import AXES, BodyModel, default_model

# Axes whose angle negates when a pose is mirrored through the sagittal plane.
_MIRRORED_AXES = ("z", "x")


@dataclass(frozen=True)
class PassiveModel:
    """Eq. 7 coefficients for every joint and axis, in radians.

    ``k`` is ``(18, 3, 4)``: ``(k1 [1/rad], k2 [rad], k3 [1/rad], k4 [rad])``
    per joint and axis (z, x, y). ``active`` ``(18, 3)`` is False for axes
    without a spring (locked axes); ``fallback`` ``(18, 3)`` marks springs that
    are not from published tissue data.
    """

    k: np.ndarray
    active: np.ndarray
    fallback: np.ndarray

    def torque(self, joints) -> np.ndarray:
        """``(..., 18, 3)`` joint angles (rad) -> ``(..., 18, 3)`` tau_hat (N m)."""
        theta = np.asarray(joints, dtype=float)
        k1, k2, k3, k4 = np.moveaxis(self.k, -1, 0)
        with np.errstate(over="ignore"):  # far outside the range: inf, honestly
            t = np.exp(k1 * (theta - k2)) - np.exp(k3 * (k4 - theta))
        return np.where(self.active, t, 0.0)

    def gradient(self, joints) -> np.ndarray:
        """``d tau_hat / d theta`` per joint and axis, ``(..., 18, 3)`` (N m / rad)."""
        theta = np.asarray(joints, dtype=float)
        k1, k2, k3, k4 = np.moveaxis(self.k, -1, 0)
        with np.errstate(over="ignore"):
            g = k1 * np.exp(k1 * (theta - k2)) + k3 * np.exp(k3 * (k4 - theta))
        return np.where(self.active, g, 0.0)


def mirror_coefficients(k1: float, k2: float, k3: float, k4: float) -> tuple[float, float, float, float]:
    """Coefficients of the same spring seen along the negated axis.

    With theta' = -theta and tau' = -tau: exp(k1(theta - k2)) - exp(k3(k4 - theta))
    becomes exp(k3(theta' + k4)) - exp(k1(-k2 - theta')).
    """
    return k3, -k4, k1, -k2


def _axis_coefficients(spec: dict, rng: np.ndarray, defaults: dict, where: str) -> tuple[float, ...]:
    """(k1, k2, k3, k4) in rad for one axis from its body.toml entry and range (rad)."""
    if all(key in spec for key in ("k1", "k2_deg", "k3", "k4_deg")):
        return (float(spec["k1"]), np.deg2rad(spec["k2_deg"]), float(spec["k3"]), np.deg2rad(spec["k4_deg"]))
    if not spec.get("fallback"):
        raise ValueError(f"body file: {where}: give k1, k2_deg, k3, k4_deg, or fallback = true")
    # A limit spring giving exactly torque_at_limit at each end of the range.
    stiff = float(spec.get("stiffness", defaults["fallback_stiffness"]))
    at_limit = float(spec.get("torque_at_limit", defaults["fallback_torque_at_limit"]))
    shift = np.log(at_limit) / stiff
    lo, hi = rng
    return (stiff, hi - shift, stiff, lo + shift)


def build_passive(model: BodyModel) -> PassiveModel:
    """The :class:`PassiveModel` of ``model`` from its body file's ``[passive]`` tables."""
    raw = dict(model.data.get("passive", {}))
    defaults = {
        "fallback_stiffness": raw.pop("fallback_stiffness", 20.0),
        "fallback_torque_at_limit": raw.pop("fallback_torque_at_limit", 5.0),
    }
    unknown = set(raw) - set(model.joint_names)
    if unknown:
        raise ValueError(f"body file: [passive]: unknown joints {sorted(unknown)}")
    n = model.n_joints
    k = np.zeros((n, 3, 4))
    k[..., 0] = k[..., 2] = 1.0  # harmless values where inactive
    active = np.zeros((n, 3), dtype=bool)
    fallback = np.zeros((n, 3), dtype=bool)
    for j, name in enumerate(model.joint_names):
        mirrored = name not in raw and sides.side(name) == "r" and sides.left_of(name) in raw
        spec = raw.get(sides.left_of(name) if mirrored else name, {})
        src_range = model.joint_range[model.joint_index(sides.left_of(name))] if mirrored else model.joint_range[j]
        for a, ax in enumerate(AXES):
            if model.locked[j, a] or ax not in spec:
                continue
            coeffs = _axis_coefficients(spec[ax], src_range[a], defaults, f"[passive.{name}] {ax}")
            if mirrored and ax in _MIRRORED_AXES:
                coeffs = mirror_coefficients(*coeffs)
            k[j, a] = coeffs
            active[j, a] = True
            fallback[j, a] = bool(spec[ax].get("fallback", False))
    return PassiveModel(k=k, active=active, fallback=fallback)


_CACHE: dict[int, tuple[BodyModel, PassiveModel]] = {}


def passive_model(model: BodyModel | None = None) -> PassiveModel:
    """The (cached) passive model of ``model`` (default: the shipped body)."""
    model = model or default_model()
    hit = _CACHE.get(id(model))
    if hit is None or hit[0] is not model:
        hit = _CACHE[id(model)] = (model, build_passive(model))
    return hit[1]


def passive_torque(joints, model: BodyModel | None = None) -> np.ndarray:
    """tau_hat for joint angles ``(..., 18, 3)`` rad -> ``(..., 18, 3)`` N m (ZXY order)."""
    return passive_model(model).torque(joints)
