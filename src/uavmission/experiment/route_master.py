"""The restricted master LP of the route bound (:mod:`.route_bound`): ``min sum x_r`` over the walks found so
far, ``sum_r a_ir x_r >= 1`` for every cell i, ``x >= 0``, solved by HiGHS (``scipy.optimize.linprog``).

Why HiGHS: covering LPs are very degenerate (many basic columns at zero, so that most pivots move nothing), and
our own revised primal simplex stalled on them: up to 49 s of pivots for one solve on a 186-cell field, most
of a 23-minute bound on a 700 x 700 m field, and nothing proved above lb_s on 900 x 900 m within its caps.
HiGHS' dual simplex, with its perturbations and dual steepest edge, solves them from scratch in a tenth of a
second or so (a few thousand columns), without stalling.

scipy is a benchmark and test dependency only (the ``bench`` and ``test`` extras), imported here alone and
only when a master solves: ``plan`` never calls the route bound, and the package imports without scipy.
The bound does not rest on this LP: its DP checks whatever prices it is given, so an LP solver's tolerances
can cost tightness, never validity.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]


class Master:
    """The covering LP over the columns added so far, with a mask of the columns allowed (a walk longer
    than the current makespan is not).

    HiGHS starts from scratch at every solve (scipy gives no warm start), in time growing with the columns,
    and column generation keeps thousands; so a solve works on the active columns only: the new ones, the
    last solution's and the ``keep`` x rows cheapest at the last duals, trimmed to those when more than
    twice as many are active. The allowed columns left out are priced at the new duals (one product); the
    negative ones become active for the next solve and ``complete`` says whether there were none, i.e.
    whether the value and duals are those of the LP over all the allowed columns. Either way the value is
    at least that LP's (fewer columns), so a value <= N still means no prices prove the makespan."""

    def __init__(self, rows: int, *, keep: float = 2.0) -> None:
        self.rows = rows
        self._a = np.zeros((rows, 64))
        self._n = 0
        self.allowed = np.zeros(0, dtype=bool)
        self._active = np.zeros(0, dtype=bool)
        self._keep = keep
        self.complete = True

    @property
    def columns(self) -> int:
        return self._n

    def add(self, cols: FloatArray) -> None:
        """Append columns (rows x c), allowed and active."""
        cols = cols.reshape(self.rows, -1)
        c = cols.shape[1]
        if self._n + c > self._a.shape[1]:
            grown = np.zeros((self.rows, max(2 * self._a.shape[1], self._n + c)))
            grown[:, : self._n] = self._a[:, : self._n]
            self._a = grown
        self._a[:, self._n : self._n + c] = cols
        self._n += c
        self.allowed = np.r_[self.allowed, np.ones(c, dtype=bool)]
        self._active = np.r_[self._active, np.ones(c, dtype=bool)]

    def allow(self, mask: npt.NDArray[np.bool_]) -> None:
        """Allow only these columns."""
        self.allowed = mask.copy()

    def solve(self) -> tuple[FloatArray, float]:
        """Duals ``y >= 0`` (clipped) of the covering rows and the objective over the active allowed columns
        (all the allowed ones if those leave a row uncovered)."""
        a = self._a[:, : self._n]
        use = np.flatnonzero(self.allowed & self._active)
        got = _cover(a[:, use]) if use.size else None
        if got is None:
            use = np.flatnonzero(self.allowed)
            self._active = self.allowed.copy()
            got = _cover(a[:, use])
        if got is None:
            raise ValueError("the covering LP is infeasible: a cell has no allowed walk")
        x, y, value = got
        red = 1.0 - y @ a
        enter = self.allowed & ~self._active & (red < -1e-9)
        self.complete = not enter.any()
        if int(self._active.sum()) > 2 * self._keep * self.rows:
            support = np.zeros(self._n, dtype=bool)
            support[use[x > 0]] = True
            rest = np.flatnonzero(self.allowed & ~support)
            self._active = support
            self._active[rest[np.argsort(red[rest])[: int(self._keep * self.rows)]]] = True
        self._active |= enter
        return np.maximum(y, 0.0), value


def _cover(a: FloatArray) -> tuple[FloatArray, FloatArray, float] | None:
    """``min sum x, a x >= 1, x >= 0`` by HiGHS: (x, the rows' duals, the objective), or None if HiGHS
    found no optimum (infeasible: a row no column covers)."""
    from scipy.optimize import linprog  # benchmark/test extra only: see the module docstring
    from scipy.sparse import csc_array

    rows, n = a.shape
    res = linprog(np.ones(n), A_ub=csc_array(-a), b_ub=-np.ones(rows), bounds=(0, None), method="highs")
    if res.status != 0:
        return None
    y = -np.asarray(res.ineqlin.marginals, dtype=np.float64)
    return np.asarray(res.x, dtype=np.float64), y, float(res.fun)
