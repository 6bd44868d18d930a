"""Passive joint resistance (Eqs. 7-8): data, signs, fallbacks, mirroring."""

import tomllib
from importlib import resources

import numpy as np

from dessin.model.body import default_model
from dessin.model.passive import mirror_coefficients, passive_model

M = default_model()
P = passive_model(M)


def test_every_free_axis_has_a_spring_and_locked_axes_none():
    assert (P.active == ~M.locked).all()
    np.testing.assert_array_equal(P.torque(np.full((18, 3), 0.3))[M.locked], 0.0)


def test_springs_push_back_near_the_limits():
    """At the upper limit the joint must add positive torque (the tissue pushes down), at the lower negative."""
    lo, hi = M.joint_range[..., 0], M.joint_range[..., 1]
    up = P.torque(hi)
    down = P.torque(lo)
    assert (up[P.active] > 0).all(), np.argwhere(P.active & (up <= 0))
    assert (down[P.active] < 0).all(), np.argwhere(P.active & (down >= 0))
    # Monotonic: stiffer towards each end.
    mid = 0.5 * (lo + hi)
    assert (P.gradient(mid)[P.active] > 0).all()
    assert (P.torque(hi + 0.05)[P.active] > up[P.active]).all()


def test_eq7_formula_on_a_published_row():
    """Hip flexion from Anderson & Pandy, mapped to our axis (flexion -Y): check the formula by hand."""
    j, y = M.joint_index("hip_l"), 2
    theta = np.deg2rad(-100.0)  # deep flexion
    k1, k2, k3, k4 = 21.88, np.deg2rad(38.9), 5.05, np.deg2rad(-93.6)
    expected = np.exp(k1 * (theta - k2)) - np.exp(k3 * (k4 - theta))
    q = np.zeros((18, 3))
    q[j, y] = theta
    assert P.torque(q)[j, y] == expected
    # The source's passive moment about its own axis (q = -theta):
    # tau_src = K1 exp(K2 (q - th2)) + K3 exp(K4 (q - th1)). About our axis the
    # tissue gives -tau_src, so the joint must add +tau_src (NOTES' k's are rounded).
    q_src = -theta
    tau_src = -2.44 * np.exp(5.05 * (q_src - np.deg2rad(103.7))) + 1.51 * np.exp(-21.88 * (q_src - np.deg2rad(-40.0)))
    assert abs(P.torque(q)[j, y] - tau_src) < 0.02 * abs(tau_src)


def test_fallback_springs_give_the_stated_torque_at_the_limits():
    data = tomllib.loads(resources.files("dessin").joinpath("data/body.toml").read_text())["passive"]
    at_limit = data["fallback_torque_at_limit"]
    lo, hi = M.joint_range[..., 0], M.joint_range[..., 1]
    checked = 0
    for j, name in enumerate(M.joint_names):
        spec = data.get(name, data.get(name[:-2] + "_l", {}))
        for a, ax in enumerate("zxy"):
            if P.active[j, a] and spec.get(ax, {}).keys() == {"fallback"}:
                k1, k2, k3, k4 = P.k[j, a]
                assert abs(np.exp(k1 * (hi[j, a] - k2)) - at_limit) < 1e-9
                assert abs(np.exp(k3 * (k4 - lo[j, a])) - at_limit) < 1e-9
                assert P.fallback[j, a]
                checked += 1
    assert checked >= 20  # neck, head, wrist, shoulder girdle, thorax, ... all marked


def test_mirror_rule_is_an_involution_and_mirrors_the_torque():
    k = (14.0, 0.3, 9.0, -0.7)
    assert mirror_coefficients(*mirror_coefficients(*k)) == k
    th = np.linspace(-1, 1, 7)
    t = np.exp(k[0] * (th - k[1])) - np.exp(k[2] * (k[3] - th))
    m = mirror_coefficients(*k)
    tm = np.exp(m[0] * (-th - m[1])) - np.exp(m[2] * (m[3] + th))
    np.testing.assert_allclose(tm, -t)


def test_right_side_mirrors_left():
    rng = np.random.default_rng(0)
    q = rng.uniform(M.joint_range[..., 0], M.joint_range[..., 1])
    flip = np.array([-1.0, -1.0, 1.0])
    qm = q.copy()
    for name in M.joint_names:
        if name.endswith("_l"):
            l, r = M.joint_index(name), M.joint_index(name[:-2] + "_r")
            qm[r], qm[l] = q[l] * flip, q[r] * flip
    tl, tm = P.torque(q), P.torque(qm)
    for name in M.joint_names:
        if name.endswith("_l"):
            l, r = M.joint_index(name), M.joint_index(name[:-2] + "_r")
            np.testing.assert_allclose(tm[r], tl[l] * flip, rtol=1e-12, atol=1e-12)


def test_a_batch_is_each_pose_on_its_own():
    """Five different poses at once give what each gives alone, axis by axis by Eq. 7, and the
    gradient is the derivative of the torque (central differences)."""
    rng = np.random.default_rng(4)
    lo, hi = M.joint_range[..., 0], M.joint_range[..., 1]
    q = lo + rng.random((5, 18, 3)) * (hi - lo)
    batch = P.torque(q)
    assert batch.shape == (5, 18, 3)
    for b in range(5):
        np.testing.assert_array_equal(batch[b], P.torque(q[b]))
        for j, a in zip(*np.nonzero(P.active)):
            k1, k2, k3, k4 = P.k[j, a]
            theta = q[b, j, a]
            assert batch[b, j, a] == np.exp(k1 * (theta - k2)) - np.exp(k3 * (k4 - theta))
    assert len({batch[b].tobytes() for b in range(5)}) == 5  # the poses differ, and so do their torques
    h = 1e-6
    numeric = (P.torque(q + h) - P.torque(q - h)) / (2 * h)
    np.testing.assert_allclose(P.gradient(q)[:, P.active], numeric[:, P.active], rtol=1e-5, atol=1e-6)
