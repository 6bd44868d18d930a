"""The batched NNLS solver against scipy's (an independent implementation)."""

import numpy as np
from scipy.optimize import lsq_linear, nnls as scipy_nnls

from dessin.physics.nnls import nnls


def test_plain_nnls_matches_scipy():
    rng = np.random.default_rng(0)
    b, m, n = 16, 30, 20
    a = rng.normal(size=(b, m, n))
    y = rng.normal(size=(b, m))
    h = np.einsum("bki,bkj->bij", a, a)
    g = np.einsum("bki,bk->bi", a, y)
    x, ok = nnls(h, g)
    assert ok.all()
    for i in range(b):
        np.testing.assert_allclose(x[i], scipy_nnls(a[i], y[i])[0], atol=1e-8)
    assert ((x > 0).sum(axis=1) < n).all()  # the bounds are active: a real test


K, RIDGE = 1e6, 1e-6  # moderate heavy-row weight (lsq_linear stays accurate), the solver's tie-breaker


def _heavy_rows(rng, b: int, n: int, rows: int, heavy: int):
    """A batch of 1/2|T x - t|^2 + k/2 |A x - e|^2 problems whose heavy rows are reachable with x >= 0,
    and its normal equations (h with the ridge, g)."""
    t_rows = rng.normal(size=(b, rows, n))
    t = rng.normal(size=(b, rows))
    a = rng.normal(size=(b, heavy, n))
    e = np.einsum("bri,bi->br", a, np.abs(rng.normal(size=(b, n))))
    h = np.einsum("bki,bkj->bij", t_rows, t_rows) + RIDGE * np.eye(n)
    g = np.einsum("bki,bk->bi", t_rows, t)
    return t_rows, t, a, e, h, g


def test_heavy_rows_match_a_stacked_bounded_least_squares():
    """1/2|T x - t|^2 + k/2 |A x - e|^2 with k = 1e6 (moderate, so lsq_linear is accurate)."""
    rng = np.random.default_rng(1)
    b, n = 8, 24
    t_rows, t, a, e, h, g = _heavy_rows(rng, b, n, 12, 4)
    k, ridge = K, RIDGE
    start = rng.random(n) < 0.5  # a poor warm start must not change the answer
    x, ok = nnls(h, g, a, e, k, start=start)
    assert ok.all()
    for i in range(b):
        stacked = np.vstack([t_rows[i], np.sqrt(k) * a[i], np.sqrt(ridge) * np.eye(n)])
        rhs = np.concatenate([t[i], np.sqrt(k) * e[i], np.zeros(n)])
        ref = lsq_linear(stacked, rhs, bounds=(0, np.inf), method="bvls", tol=1e-14).x
        np.testing.assert_allclose(x[i], ref, atol=1e-6)
        assert np.linalg.norm(a[i] @ x[i] - e[i]) < 1e-4


def test_guess_then_compiled_fallback_gives_the_same_optimum():
    """The statics path: a support guess settles some problems, SciPy's NNLS the rest."""
    rng = np.random.default_rng(2)
    b, n = 6, 16
    t_rows, t, a, e, h, g = _heavy_rows(rng, b, n, 10, 3)
    k, ridge = K, RIDGE
    exact, _ = nnls(h, g, a, e, k)

    def stacked(i):
        return (np.vstack([t_rows[i], np.sqrt(k) * a[i], np.sqrt(ridge) * np.eye(n)]),
                np.concatenate([t[i], np.sqrt(k) * e[i], np.zeros(n)]))

    guess = exact > 0
    guess[1:3] = ~guess[1:3]  # wrong for two problems
    x, ok = nnls(h, g, a, e, k, start=guess, stacked=stacked)
    assert ok.all()
    np.testing.assert_allclose(x, exact, atol=1e-6)


def test_a_single_problem_takes_its_own_path_to_the_same_optimum():
    """B = 1 (each suggestion's input and result) runs a plain-indexing copy of the method:
    it must give the batch's optimum, from no guess, a poor guess and the right one."""
    rng = np.random.default_rng(3)
    b, n = 6, 20
    t_rows, t, a, e, h, g = _heavy_rows(rng, b, n, 10, 3)
    batch, ok = nnls(h, g, a, e, K)
    assert ok.all()
    for i in range(b):
        one = slice(i, i + 1)
        for start in (None, rng.random(n) < 0.5, batch[i] > 0):
            x, ok1 = nnls(h[one], g[one], a[one], e[one], K, start=start)
            assert ok1.all()
            np.testing.assert_allclose(x[0], batch[i], atol=1e-8)
        plain, _ = nnls(h[one], g[one])  # no heavy rows
        ref = scipy_nnls(np.vstack([t_rows[i], np.sqrt(RIDGE) * np.eye(n)]), np.concatenate([t[i], np.zeros(n)]))[0]
        np.testing.assert_allclose(plain[0], ref, atol=1e-8)
    assert ((batch > 0).sum(axis=1) < n).all()  # the bounds are active: a real test


def test_one_problem_without_a_guess_begins_from_every_variable(monkeypatch):
    """A single problem with most variables positive at its optimum (a contact's pyramid edges):
    beginning from all of them reaches the optimum of beginning from none in fewer passive solves."""
    from dessin.physics import nnls as module

    rng = np.random.default_rng(4)
    n = 30
    t_rows, _, a, _, h, _ = _heavy_rows(rng, 1, n, 40, 3)
    held = np.abs(rng.normal(size=(1, n))) * (rng.random((1, n)) < 0.8)  # 4 in 5 edges carry force
    e = np.einsum("bri,bi->br", a, held)
    g = np.einsum("bki,bk->bi", t_rows, np.einsum("bki,bi->bk", t_rows, held) + 0.01 * rng.normal(size=(1, 40)))
    solves = []
    real = module._One.solve
    monkeypatch.setattr(module._One, "solve", lambda self, passive: solves.append(1) or real(self, passive))
    guessed, ok = nnls(h, g, a, e, K)
    n_guessed = len(solves)
    solves.clear()
    plain, ok_plain = nnls(h, g, a, e, K, start=np.zeros(n, dtype=bool))
    assert ok.all() and ok_plain.all()
    assert (plain > 0).sum() > n // 2  # most edges carry force, as at a real contact
    np.testing.assert_allclose(guessed, plain, rtol=1e-9, atol=1e-12)
    assert n_guessed < len(solves) / 3
