"""Non-negative least squares for a whole batch of small problems at once.

Each of the B problems is

    minimise  1/2 x' H x - g' x + k/2 |A x - e|^2   subject to  x >= 0,

``H`` ``(B, n, n)`` symmetric positive definite (a Gram matrix plus a small
ridge), ``g`` ``(B, n)``, and an optional heavily weighted block of rows
``A`` ``(B, m, n)``, ``e`` ``(B, m)`` with weight ``k`` (the statics'
equilibrium rows). The heavy rows are never squared into normal equations
(that would bury the light terms under round-off): the optimum on a passive
set F solves the augmented, quasi-definite system

    [ H_FF   A_F' ] [ x_F ]   [ g_F ]
    [ A_F   -I/k  ] [ nu  ] = [ e   ],      nu = k (A x - e).

Two ways through a batch (:func:`nnls`):

- with a guess of the support (a nearby pose's) and the problems also in
  plain least-squares form: one batched solve on the guess settles every
  problem for which it is exactly right (the KKT conditions hold), and
  SciPy's compiled, QR-based Lawson-Hanson takes the rest one by one. This
  is the statics' path: finite-difference batches share one support, and
  for diverse batches (CMA-ES populations) the compiled loop beats
  lock-step iterations (measured: 2-3x);
- otherwise Lawson-Hanson's active set here, run in lock step over the
  batch (finished problems drop out). Its passive sets tend to be large, so
  after the first solve each passive solve goes through one inverse of the
  full system and a Schur complement of the size of the zero set.

Either way the result is the optimum up to round-off (tests compare with
SciPy's bounded least squares).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class _Problem:
    """The batch's data, and ``rows``: which problems the current step works on.

    Narrowing to a subset (:meth:`take`) only changes ``rows``; the big
    arrays are indexed on use, never copied.
    """

    h_all: np.ndarray  # (B0, n, n)
    g_all: np.ndarray  # (B0, n)
    a_all: np.ndarray  # (B0, m, n), m may be 0
    e_all: np.ndarray  # (B0, m)
    k: float
    rows: np.ndarray | None = None  # (B,) indices into the batch; None: all
    # Shared by every subset: "kinv" (B0, n+m, n+m) inverse of the full system
    # and "u" (B0, n+m) its solution (all passive), made on the second passive
    # solve (a right warm start needs only one); "solves" counts them.
    store: dict = field(default_factory=lambda: {"kinv": None, "u": None, "solves": 0}, repr=False)

    @property
    def kinv_all(self):
        return self.store["kinv"]

    @property
    def u_all(self):
        return self.store["u"]

    def _pick(self, v):
        return v if self.rows is None else v[self.rows]

    @property
    def h(self):
        return self._pick(self.h_all)

    @property
    def g(self):
        return self._pick(self.g_all)

    @property
    def a(self):
        return self._pick(self.a_all)

    @property
    def e(self):
        return self._pick(self.e_all)

    @property
    def shape(self) -> tuple[int, int, int]:
        b = self.g_all.shape[0] if self.rows is None else len(self.rows)
        return b, self.g_all.shape[1], self.a_all.shape[1]

    def take(self, idx) -> "_Problem":
        rows = np.asarray(idx) if self.rows is None else self.rows[idx]
        return _Problem(self.h_all, self.g_all, self.a_all, self.e_all, self.k, rows, self.store)

    def factor(self) -> None:
        """Invert the full system once (all problems), for the Schur-complement passive solves."""
        b, n = self.g_all.shape
        m = self.a_all.shape[1]
        kkt = np.zeros((b, n + m, n + m))
        kkt[:, :n, :n] = self.h_all
        if m:
            kkt[:, n:, :n] = self.a_all
            kkt[:, :n, n:] = np.swapaxes(self.a_all, 1, 2)
            kkt[:, np.arange(n, n + m), np.arange(n, n + m)] = -1.0 / self.k
        kinv = np.linalg.inv(kkt)
        self.store["kinv"] = kinv
        self.store["u"] = np.einsum("bij,bj->bi", kinv, np.concatenate([self.g_all, self.e_all], axis=1))

    def dual(self, x: np.ndarray, nu: np.ndarray) -> np.ndarray:
        """H x - g + A' nu: the gradient; >= 0 off the passive set at the optimum."""
        y = np.einsum("bij,bj->bi", self.h, x) - self.g
        if nu.shape[1]:
            y += np.einsum("bri,br->bi", self.a, nu)
        return y

    def solve_passive(self, passive: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The optimum on each passive set (zero off it) and the dual there: (x, y), both (B, n)."""
        b, n, m = self.shape
        if b == 0:
            return np.zeros((0, n)), np.zeros((0, n))
        c_count = n - passive.sum(axis=1)
        c_max = int(c_count.max())
        self.store["solves"] += 1
        if self.store.get("factor") and self.kinv_all is None and self.store["solves"] > 1:
            self.factor()
        if self.kinv_all is not None and c_max < n - c_count.min() + m:  # the smaller system
            return self._solve_schur(passive, c_count, c_max)
        return self._solve_direct(passive)

    def _solve_schur(self, passive, c_count, c_max):
        """Force x_C = 0 on the complement C through the full inverse: one |C| x |C| solve."""
        b, n, m = self.shape
        batch = np.arange(b) if self.rows is None else self.rows
        u = self.u_all[batch]
        if c_max:
            order = np.argsort(passive, axis=1, kind="stable")[:, :c_max]  # complement first
            valid = np.arange(c_max)[None, :] < c_count[:, None]
            cols = self.kinv_all[batch[:, None, None], np.arange(n + m)[None, :, None], order[:, None, :]]
            s = np.take_along_axis(cols, order[:, :, None], axis=1)  # (B, c, c): Kinv_CC
            s = np.where(valid[:, :, None] & valid[:, None, :], s, 0.0)
            diag = np.arange(c_max)
            s[:, diag, diag] += ~valid
            rhs = np.where(valid, np.take_along_axis(u, order, axis=1), 0.0)
            delta = np.linalg.solve(s, -rhs[..., None])[..., 0]
            u = u + np.einsum("bjc,bc->bj", cols, np.where(valid, delta, 0.0))
        x = np.where(passive, u[:, :n], 0.0)
        return x, self.dual(x, u[:, n:])

    def _solve_direct(self, passive):
        """Gather the passive variables to the front and solve the (|F| + m) system."""
        b, n, m = self.shape
        count = passive.sum(axis=1)
        p = int(count.max())
        rows = np.arange(b)[:, None]
        order = np.argsort(~passive, axis=1, kind="stable")[:, :p]  # passive first
        valid = np.arange(p)[None, :] < count[:, None]
        kkt = np.zeros((b, p + m, p + m))
        hc = self.h[rows[:, :, None], order[:, :, None], order[:, None, :]]
        kkt[:, :p, :p] = np.where(valid[:, :, None] & valid[:, None, :], hc, 0.0)
        diag = np.arange(p)
        kkt[:, diag, diag] += ~valid
        rhs = np.zeros((b, p + m))
        rhs[:, :p] = np.where(valid, self.g[rows, order], 0.0)
        if m:
            ac = np.where(valid[:, None, :], np.take_along_axis(self.a, order[:, None, :], axis=2), 0.0)
            kkt[:, p:, :p] = ac
            kkt[:, :p, p:] = np.swapaxes(ac, 1, 2)
            kkt[:, np.arange(p, p + m), np.arange(p, p + m)] = -1.0 / self.k
            rhs[:, p:] = self.e
        sol = np.linalg.solve(kkt, rhs[..., None])[..., 0]
        x = np.zeros((b, n))
        x[rows, order] = np.where(valid, sol[:, :p], 0.0)
        return x, self.dual(x, sol[:, p:])


def nnls(
    h: np.ndarray,
    g: np.ndarray,
    a: np.ndarray | None = None,
    e: np.ndarray | None = None,
    k: float = 1.0,
    *,
    start: np.ndarray | None = None,
    stacked=None,
    tol: float = 1e-12,
) -> tuple[np.ndarray, np.ndarray]:
    """Solve the batch. Returns ``(x, converged)``: ``(B, n)`` and ``(B,)`` bool.

    ``start`` (``(n,)`` or ``(B, n)`` bool) is an optional guess of the
    variables that end up positive (e.g. a nearby pose's solution): one
    batched solve on it settles every problem for which it is exactly right
    (typical of finite-difference batches). The optimum is unique, so the
    guess only saves time. ``stacked(i) -> (M, r)``: problem i as plain
    least squares ``|M x - r|^2`` (e.g. ``[T; sqrt(k) A; sqrt(ridge) I]``,
    built only when needed): the problems the guess does not
    settle are then handed one by one to SciPy's compiled Lawson-Hanson
    (QR-based), which beats the lock-step loop on diverse batches (CMA-ES
    populations). Without it the lock-step method here does them all.
    ``tol`` is relative, for the sign tests of the KKT conditions.
    """
    h = np.asarray(h, dtype=float)
    g = np.asarray(g, dtype=float)
    b, n = g.shape
    if a is None:
        a, e = np.zeros((b, 0, n)), np.zeros((b, 0))
    prob = _Problem(h, g, np.asarray(a, dtype=float), np.asarray(e, dtype=float), float(k))
    if start is None and b == 1 and stacked is None:
        # One problem and no guess (a suggestion's input): begin from every variable. Dropping
        # those that come out negative takes a few solves; adding them one at a time took one
        # solve each (the seven scenarios' inputs: 0.1-1.1 ms against 0.9-4.3 ms, the same optimum
        # bit for bit).
        start = np.ones((1, n), dtype=bool)
    if stacked is None:
        if start is not None:
            start = np.broadcast_to(np.asarray(start, dtype=bool), (b, n))
            prob.store["factor"] = True  # warm: passive sets stay large, their complements small
        return lawson_hanson(prob, tol, start=start)
    x = np.zeros((b, n))
    done = np.zeros(b, dtype=bool)
    if start is not None and np.any(start):
        x, done = _check(prob, np.broadcast_to(np.asarray(start, dtype=bool), (b, n)), tol)
    from scipy.optimize import nnls as scipy_nnls  # the rare fallback: keep SciPy (0.3 s of imports) out of start-up

    for i in np.flatnonzero(~done):
        x[i] = scipy_nnls(*stacked(i), maxiter=10 * n)[0]
    return x, np.ones(b, dtype=bool)


def _check(prob: _Problem, support: np.ndarray, tol: float) -> tuple[np.ndarray, np.ndarray]:
    """The optimum on ``support`` and whether it meets the KKT conditions (then it is the answer)."""
    x, y = prob.solve_passive(support)
    g_scale = np.maximum(_scale(prob.g), _scale(y))
    ok = np.where(support, x > 0.0, y >= -tol * g_scale).all(axis=1)
    return np.where(support, np.maximum(x, 0.0), 0.0), ok


def _scale(v: np.ndarray) -> np.ndarray:
    return np.maximum(np.abs(v).max(axis=1, keepdims=True), 1e-300)


def lawson_hanson(prob: _Problem, tol: float, start: np.ndarray | None = None):
    """Lawson-Hanson active set, in lock step over the batch. Returns ``(x, converged)``.

    ``start`` (B, n) bool: begin from the clipped optimum on that set. The
    dual comes from each passive solve (not from ``k (A x - e)``, which loses
    digits); a variable that is dropped again in the same round it entered
    is not offered again until some other variable enters for good
    (round-off cycling), and the problem counts as converged when nothing
    else violates.
    """
    b, n = prob.g.shape
    if b == 1:
        x1, ok = _lawson_hanson_one(prob, tol, None if start is None else start[0])
        return x1[None], np.array([ok])
    x = np.zeros((b, n))
    passive = np.zeros((b, n), dtype=bool)
    y = np.zeros((b, n))
    if start is not None and start.any():
        x, passive, y = _shrink(prob, start.copy())  # already optimal on its passive set
    else:
        y = -prob.g  # the dual at x = 0
    g_scale = _scale(prob.g)
    rows = np.arange(b)
    banned = np.zeros((b, n), dtype=bool)
    for _ in range(3 * n):
        w_out = np.where(passive | banned, -np.inf, -y)
        j = np.argmax(w_out, axis=1)
        todo = w_out[rows, j] > tol * np.maximum(g_scale[:, 0], _scale(y)[:, 0])
        if not todo.any():
            return x, np.ones(b, dtype=bool)
        idx = np.flatnonzero(todo)
        passive[idx, j[idx]] = True
        sub_x, sub_p, sub_y = x[idx], passive[idx], y[idx]
        _inner(prob.take(idx), sub_x, sub_p, sub_y, n)
        x[idx], passive[idx], y[idx] = sub_x, sub_p, sub_y
        kept = sub_p[np.arange(len(idx)), j[idx]]
        banned[idx[kept]] = False  # progress: every variable may be offered again
        banned[idx[~kept], j[idx[~kept]]] = True
    return x, np.zeros(b, dtype=bool)


def _shrink(prob: _Problem, passive: np.ndarray):
    """From a guessed support: solve on it and drop every variable that comes
    out negative, until the passive optimum is non-negative (at most n rounds,
    as the set only shrinks). Returns (x, passive, y): a valid Lawson-Hanson
    state, the optimum on its passive set."""
    b, n = prob.g.shape
    x, y = np.zeros((b, n)), np.zeros((b, n))
    todo = np.arange(b)
    for _ in range(n + 1):
        sub = prob if todo.size == b else prob.take(todo)
        s, ys = sub.solve_passive(passive[todo])
        neg = passive[todo] & (s <= 0.0)
        ok = ~neg.any(axis=1)
        x[todo[ok]], y[todo[ok]] = s[ok], ys[ok]
        passive[todo[~ok]] &= ~neg[~ok]
        todo = todo[~ok]
        if todo.size == 0:
            break
    return x, passive, y


def _inner(prob: _Problem, x, passive, y, n) -> None:
    """Lawson-Hanson's inner loop, in place: from feasible ``x`` move towards the
    passive optimum, dropping variables that reach zero, until it is
    non-negative; ``y`` gets the dual there."""
    inner = np.ones(len(x), dtype=bool)
    for _ in range(n + 1):
        k = np.flatnonzero(inner)
        if k.size == 0:
            break
        sub = prob if k.size == len(x) else prob.take(k)
        s, ys = sub.solve_passive(passive[k])
        bad = passive[k] & (s <= 0.0)
        ok = ~bad.any(axis=1)
        x[k[ok]] = s[ok]
        y[k[ok]] = ys[ok]
        inner[k[ok]] = False
        worse = k[~ok]
        if worse.size == 0:
            break
        xs, ss, bb = x[worse], s[~ok], bad[~ok]
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(bb, xs / (xs - ss), np.inf)
        step = np.clip(ratio.min(axis=1, keepdims=True), 0.0, 1.0)
        xs = xs + step * (ss - xs)
        keep = passive[worse] & (xs > 1e-14 * np.maximum(np.abs(xs).max(axis=1, keepdims=True), 1.0))
        passive[worse] = keep
        x[worse] = np.where(keep, xs, 0.0)


# ---------------------------------------------------------------- one problem


class _One:
    """One problem's passive solves, with plain indexing: the batch machinery's
    gathers cost more than the small solves themselves (a single force solve, as
    at every suggestion's input and result, took 6-9 ms in the batch code and takes 2.6-2.8 ms
    here, pose1 and pose6)."""

    def __init__(self, prob: _Problem):
        row = 0 if prob.rows is None else int(prob.rows[0])
        self.h, self.g = prob.h_all[row], prob.g_all[row]
        self.a, self.e, self.k = prob.a_all[row], prob.e_all[row], prob.k
        self.m = self.e.size

    def solve(self, passive: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(x, y): the optimum on ``passive`` (zero off it) and the dual there."""
        idx = np.flatnonzero(passive)
        p, m = idx.size, self.m
        kkt = np.empty((p + m, p + m))
        kkt[:p, :p] = self.h[np.ix_(idx, idx)]
        kkt[p:, :p] = self.a[:, idx]
        kkt[:p, p:] = kkt[p:, :p].T
        kkt[p:, p:] = np.diag(np.full(m, -1.0 / self.k)) if m else 0.0
        sol = np.linalg.solve(kkt, np.concatenate([self.g[idx], self.e]))
        x = np.zeros(self.g.size)
        x[idx] = sol[:p]
        y = self.h @ x - self.g
        if m:
            y += self.a.T @ sol[p:]
        return x, y


def _lawson_hanson_one(prob: _Problem, tol: float, start: np.ndarray | None) -> tuple[np.ndarray, bool]:
    """:func:`lawson_hanson` for a single problem, step for step the same method."""
    one = _One(prob)
    n = one.g.size
    passive = np.zeros(n, dtype=bool)
    x, y = np.zeros(n), -one.g
    if start is not None and start.any():
        passive = start.copy()
        for _ in range(n + 1):  # _shrink: drop what comes out negative until the optimum is >= 0
            x, y = one.solve(passive)
            neg = passive & (x <= 0.0)
            if not neg.any():
                break
            passive &= ~neg
    g_scale = max(float(np.abs(one.g).max(initial=0.0)), 1e-300)
    banned = np.zeros(n, dtype=bool)
    for _ in range(3 * n):
        w_out = np.where(passive | banned, -np.inf, -y)
        j = int(np.argmax(w_out))
        if not w_out[j] > tol * max(g_scale, float(np.abs(y).max(initial=0.0)), 1e-300):
            return x, True
        passive[j] = True
        x, y = _inner_one(one, x, passive, n)
        if passive[j]:
            banned[:] = False  # progress: every variable may be offered again
        else:
            banned[j] = True
    return x, False


def _inner_one(one: _One, x: np.ndarray, passive: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_inner` for one problem: ``passive`` is updated in place; returns (x, y)."""
    for _ in range(n + 1):
        s, ys = one.solve(passive)
        bad = passive & (s <= 0.0)
        if not bad.any():
            return s, ys
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(bad, x / (x - s), np.inf)
        x = x + min(max(float(ratio.min()), 0.0), 1.0) * (s - x)
        keep = passive & (x > 1e-14 * max(float(np.abs(x).max()), 1.0))
        passive[:] = keep
        x = np.where(keep, x, 0.0)
    return x, one.solve(passive)[1]
