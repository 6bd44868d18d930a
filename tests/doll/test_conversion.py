"""Ticks -> servo angles -> ZXY -> servo angles -> ticks, for random poses, near gimbal lock too."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from dessin.doll.description import doll_from_dict, load_doll
from dessin.model.rotation import matrix_from_euler_zxy
from dessin.doll.servo_angles import ServoMap, chain_angles, chain_rotation
from dessin.doll.ticks import Ticks

RNG = np.random.default_rng(4)


@pytest.fixture(scope="module")
def doll():
    return load_doll()


def _calibrated(doll):
    """The reference doll with scattered zero ticks, as a real calibration leaves them."""
    raw = dict(doll.raw)
    raw["servo"] = [dict(s, zero_ticks=int(z)) for s, z in zip(raw["servo"], RNG.integers(0, 4096, len(raw["servo"])))]
    return doll_from_dict(raw)


def test_ticks_round_trip_random_poses(doll):
    d = _calibrated(doll)
    smap, ticks = ServoMap(d), Ticks(d)
    q = RNG.uniform(d.limits[:, 0], d.limits[:, 1], (500, len(d.servos)))
    raw = ticks.goal_ticks(q, np.tile(ticks.single_turn_ticks(np.zeros(len(d.servos))), (500, 1)))
    # Multi-turn counts (torque off) must not matter: add whole turns.
    raw = raw + 4096 * RNG.integers(-3, 4, raw.shape)
    q_read = ticks.angles(raw)
    assert np.abs(q_read - q).max() <= np.pi / 4096 + 1e-12  # half a tick
    joints = smap.joints_from_servos(q_read)
    q_back = smap.servos_from_joints(joints, reference=q_read)
    assert np.abs(q_back - q_read).max() < 1e-9
    back = ticks.goal_ticks(q_back, raw)
    assert np.array_equal(back, raw)


@pytest.mark.parametrize("joint", ["shoulder_l", "hip_r", "ankle_l", "abdomen", "elbow_r"])
def test_joint_rotation_is_the_product_in_mechanical_order(doll, joint):
    """Each joint's rotation is its servos' rotations multiplied from the body outwards, in the
    order the doll file gives (scipy's intrinsic sequence, not dessin's own chain_rotation)."""
    smap = ServoMap(doll)
    q = np.zeros(len(doll.servos))
    chain = sorted(doll.chains[joint], key=lambda i: doll.raw["servo"][i].get("order", 1))
    angles = [0.3, 0.5, -0.7][: len(chain)]
    q[chain] = angles
    theta = smap.joints_from_servos(q)
    j = doll.model.joint_index(joint)
    sequence = "".join(doll.servos[i].axis for i in chain).upper()  # upper case: intrinsic, first turn leftmost
    expected = Rotation.from_euler(sequence, angles).as_matrix()
    assert np.allclose(matrix_from_euler_zxy(theta[j]), expected, atol=1e-12)
    if len(chain) > 1:  # the order matters: the reversed product is another rotation
        assert not np.allclose(expected, Rotation.from_euler(sequence[::-1], angles[::-1]).as_matrix(), atol=1e-3)
    # The joints without servos stay at zero.
    assert np.all(theta[doll.model.joint_index("wrist_l")] == 0)


@pytest.mark.parametrize("axes", ["yxz", "zxy", "xyz", "zyx", "yzx", "xzy"])
def test_full_gimbal_closed_form_through_gimbal_lock(axes):
    # A path that crosses the middle axis' +-90 degrees: continuous, no whole-turn jump.
    t = np.linspace(0, 1, 2001)
    q = np.stack([0.8 * np.sin(3 * t), np.pi / 2 + 0.4 * (t - 0.5), -0.6 * np.cos(2 * t)], -1)
    r = chain_rotation(axes, q)
    out, ref = [], q[0]
    for k in range(len(t)):
        ref = chain_angles(axes, r[k], reference=ref)
        out.append(ref)
    out = np.array(out)
    assert np.abs(chain_rotation(axes, out) - r).max() < 1e-5
    assert np.abs(np.diff(out, axis=0)).max() < 0.05  # each step is tiny: never a jump


def test_near_lock_round_trip_exact_rotation(doll):
    smap = ServoMap(doll)
    q = RNG.uniform(doll.limits[:, 0], doll.limits[:, 1], (300, len(doll.servos)))
    for joint in ("shoulder_l", "hip_r"):
        q[:, doll.chains[joint][1]] = np.sign(RNG.uniform(-1, 1, 300)) * np.pi / 2 + RNG.normal(0, 1e-4, 300)
    q = np.clip(q, doll.limits[:, 0], doll.limits[:, 1])
    theta = smap.joints_from_servos(q)
    back = smap.servos_from_joints(theta, reference=q)
    for joint, idx in doll.chains.items():
        axes = "".join(doll.servos[i].axis for i in idx)
        assert np.abs(chain_rotation(axes, back[:, idx]) - chain_rotation(axes, q[:, idx])).max() < 1e-6


def test_fewer_axes_give_the_nearest_reachable():
    # A rotation the Y-then-X chain cannot take: the answer beats a dense grid.
    target = matrix_from_euler_zxy([0.4, 0.3, -0.5])
    q = chain_angles("yx", target)
    best = np.linalg.norm(chain_rotation("yx", q) - target)
    a, b = np.meshgrid(np.linspace(-np.pi, np.pi, 721), np.linspace(-np.pi, np.pi, 721))
    grid = np.linalg.norm(chain_rotation("yx", np.stack([a, b], -1)) - target, axis=(-1, -2))
    assert best <= grid.min() + 1e-9
    # And a reachable one is reproduced exactly.
    assert np.allclose(chain_angles("yx", chain_rotation("yx", [0.2, -0.9])), [0.2, -0.9])


def test_no_whole_turn_against_the_reference():
    q = chain_angles("z", chain_rotation("z", [np.pi - 0.01]), reference=[-np.pi + 0.02])
    assert abs(q[0] - (-np.pi - 0.01)) < 1e-12  # the short way, past -180


def test_projection_is_reachable_and_idempotent(doll):
    smap = ServoMap(doll)
    lo, hi = doll.model.joint_range[..., 0], doll.model.joint_range[..., 1]
    theta = RNG.uniform(lo, hi, (200, 18, 3))
    p = smap.project(theta)
    assert np.allclose(smap.project(p), p, atol=1e-9)
    q = smap.servos_from_joints(p)
    assert np.all(q >= doll.limits[:, 0] - 1e-12) and np.all(q <= doll.limits[:, 1] + 1e-12)


def test_zxy_near_its_own_gimbal_lock_round_trips(doll):
    """ZXY angles with x near +-90 degrees (an arm raised sideways): ZXY -> servos -> ticks -> servos -> ZXY."""
    smap, ticks = ServoMap(doll), Ticks(doll)
    j = doll.model.joint_index("shoulder_l")
    theta = np.zeros((400, 18, 3))
    theta[:, j, 0] = RNG.uniform(-0.3, 0.3, 400)
    theta[:, j, 1] = np.pi / 2 + RNG.normal(0, 1e-3, 400) * RNG.choice([1, 1e-3], 400)
    theta[:, j, 2] = RNG.uniform(-0.5, 0.3, 400)
    q = smap.servos_from_joints(theta, clamp=False)
    inside = np.all((q >= doll.limits[:, 0]) & (q <= doll.limits[:, 1]), axis=-1)
    assert inside.sum() > 100  # most of these the doll can take
    theta, q = theta[inside], q[inside]
    raw = ticks.goal_ticks(q, np.full(q.shape, 2048))
    q_back = ticks.angles(raw)
    assert np.abs(q_back - q).max() <= np.pi / 4096 + 1e-12
    back = smap.joints_from_servos(q_back, reference=theta)
    r0 = matrix_from_euler_zxy(theta[:, j])
    r1 = matrix_from_euler_zxy(back[:, j])
    assert np.abs(r0 - r1).max() < 3e-3  # within the tick resolution
    # Near the lock only z + y is defined (a tick moves z and y apart freely):
    # that sum is kept, and no angle is ever a whole turn from its reference.
    s0, s1 = theta[:, j, 0] + theta[:, j, 2], back[:, j, 0] + back[:, j, 2]
    assert np.abs(s1 - s0).max() < 0.01
    assert np.abs(back[:, j] - theta[:, j]).max() < np.pi
