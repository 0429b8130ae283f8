"""The restricted master LP of the route bound (:mod:`.route_bound`): ``min sum x_r`` over the walks found so
far, ``sum_r a_ir x_r >= 1`` for every cell i, ``x >= 0``, by a revised primal simplex that keeps its basis
while column generation adds walks.

Column generation only ever adds columns, which keeps the last basis primal feasible: the primal simplex
goes on from it, a few pivots per round, where a dual simplex from scratch would redo them all. The
one-cell walks make the first basis (the identity, x = 1). The right-hand side is raised by up to 1e-4 at
random against the stalling that covering LPs invite (their vertices are very degenerate: with 1e-7 one
solve took up to 49 s of pivots on a 186-cell field); the duals stay feasible for the true LP, a cover of
the raised sides is one of the true, and the route bound does not rest on either (its DP checks whatever
prices it is given). A solve stops after ``pivots`` pivots all the same.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]


class Master:
    """The covering LP over the columns added so far, with a mask of the columns allowed (a walk longer
    than the current makespan is not)."""

    def __init__(self, rows: int, *, seed: int = 0) -> None:
        self.rows = rows
        self._a = np.zeros((rows, 0))
        self.allowed = np.zeros(0, dtype=bool)
        rng = np.random.default_rng(seed)
        self._rhs = 1.0 + 1e-4 * rng.random(rows)
        self._basis = np.full(rows, -1, dtype=np.int64)  # column index, or -1 - i for row i's surplus
        self._binv = np.eye(rows)
        self._fresh = True

    @property
    def columns(self) -> int:
        return int(self._a.shape[1])

    def add(self, cols: FloatArray) -> None:
        """Append columns (rows x c), allowed."""
        self._a = np.hstack([self._a, cols.reshape(self.rows, -1)])
        self.allowed = np.r_[self.allowed, np.ones(cols.reshape(self.rows, -1).shape[1], dtype=bool)]

    def allow(self, mask: npt.NDArray[np.bool_]) -> None:
        """Allow only these columns; if a basic one is dropped, start again from the one-cell columns."""
        self.allowed = mask.copy()
        basic = self._basis[self._basis >= 0]
        if basic.size and not bool(mask[basic].all()):
            self._fresh = True

    def _start(self) -> None:
        """The identity basis: one one-cell column per row (there must be one, allowed)."""
        single = (self._a > 0).sum(axis=0) == 1
        basis = np.full(self.rows, -1, dtype=np.int64)
        for c in np.flatnonzero(single & self.allowed):
            i = int(np.flatnonzero(self._a[:, c])[0])
            if basis[i] < 0 and self._a[i, c] == 1:
                basis[i] = c
        if (basis < 0).any():
            raise ValueError("a cell has no allowed one-cell walk: the makespan is below the pigeonhole bound")
        self._basis = basis
        self._binv = np.eye(self.rows)
        self._fresh = False

    def _column(self, j: int) -> FloatArray:
        if j >= 0:
            out: FloatArray = self._a[:, j]
            return out
        e = np.zeros(self.rows)
        e[-1 - j] = -1.0
        return e

    def _refactor(self) -> None:
        b = np.stack([self._column(int(j)) for j in self._basis], axis=1)
        self._binv = np.asarray(np.linalg.inv(b), dtype=np.float64)

    def solve(self, pivots: int = 5_000) -> tuple[FloatArray, float]:
        """Duals ``y >= 0`` (clipped) and the objective, after at most ``pivots`` pivots."""
        if self._fresh:
            self._start()
        cost_b = (self._basis >= 0).astype(np.float64)
        x = self._binv @ self._rhs
        tol = 1e-10
        since = 0
        for _ in range(pivots):
            y = cost_b @ self._binv
            red = 1.0 - y @ self._a
            red[~self.allowed] = np.inf
            e = int(np.argmin(red)) if red.size else -1
            best = float(red[e]) if e >= 0 else 0.0
            s = int(np.argmin(y))  # a surplus enters when its dual is negative (reduced cost y_i)
            if min(best, float(y[s])) >= -1e-9:
                break
            if float(y[s]) < best:
                col, enter = np.zeros(self.rows), -1 - s
                col[s] = -1.0
            else:
                col, enter = self._a[:, e], e
            u = self._binv @ col
            pos = u > tol
            if not pos.any():
                break  # unbounded: cannot happen with costs >= 0
            ratio = np.where(pos, x / np.where(pos, u, 1.0), np.inf)
            theta = float(ratio.min())
            ties = ratio <= theta + 1e-12
            leave = int(np.argmax(np.where(ties, u, -np.inf)))  # the largest pivot of the ties
            x = x - theta * u
            x[leave] = theta
            piv = self._binv[leave] / u[leave]
            self._binv -= np.outer(u, piv)
            self._binv[leave] = piv
            self._basis[leave] = enter
            cost_b[leave] = 1.0 if enter >= 0 else 0.0
            since += 1
            if since >= 200:
                self._refactor()
                x = self._binv @ self._rhs
                since = 0
        y = cost_b @ self._binv
        return np.maximum(y, 0.0), float(cost_b @ x)
