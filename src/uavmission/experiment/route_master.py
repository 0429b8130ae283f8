"""The restricted master LP of the route bound (:mod:`.route_bound`): ``min sum x_r`` over the walks found so
far, ``sum_r a_ir x_r >= 1`` for every cell i, ``x >= 0``, solved by HiGHS (``scipy.optimize.linprog``).

Why HiGHS: covering LPs are very degenerate (a vertex has far more tight rows than columns in the basis), and
our own revised primal simplex stalled on them: up to 49 s of pivots for one solve on a 186-cell field, most
of a 23-minute bound on a 700 x 700 m field, and nothing proved above lb_s on 900 x 900 m within its caps.
HiGHS' dual simplex, with its perturbation and pricing, solves the same LPs in milliseconds from scratch.

scipy is a benchmark and test dependency only (the ``bench`` and ``test`` extras), imported here alone and
only when a master is built: ``plan`` never calls the route bound, and the package imports without scipy.
The bound does not rest on this LP: its DP checks whatever prices it is given, so an LP solver's tolerances
can cost tightness, never validity.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]


class Master:
    """The covering LP over the columns added so far, with a mask of the columns allowed (a walk longer
    than the current makespan is not)."""

    def __init__(self, rows: int) -> None:
        self.rows = rows
        self._a = np.zeros((rows, 64))
        self._n = 0
        self.allowed = np.zeros(0, dtype=bool)

    @property
    def columns(self) -> int:
        return self._n

    def add(self, cols: FloatArray) -> None:
        """Append columns (rows x c), allowed."""
        cols = cols.reshape(self.rows, -1)
        c = cols.shape[1]
        if self._n + c > self._a.shape[1]:
            grown = np.zeros((self.rows, max(2 * self._a.shape[1], self._n + c)))
            grown[:, : self._n] = self._a[:, : self._n]
            self._a = grown
        self._a[:, self._n : self._n + c] = cols
        self._n += c
        self.allowed = np.r_[self.allowed, np.ones(c, dtype=bool)]

    def allow(self, mask: npt.NDArray[np.bool_]) -> None:
        """Allow only these columns."""
        self.allowed = mask.copy()

    def solve(self) -> tuple[FloatArray, float]:
        """Duals ``y >= 0`` (clipped) of the covering rows and the objective over the allowed columns."""
        from scipy.optimize import linprog  # benchmark/test extra only: see the module docstring
        from scipy.sparse import csc_array

        a = self._a[:, : self._n][:, self.allowed]
        res = linprog(
            np.ones(a.shape[1]), A_ub=csc_array(-a), b_ub=-np.ones(self.rows), bounds=(0, None), method="highs"
        )
        if res.status != 0:
            raise ValueError(f"the covering LP was not solved ({res.message}): is a cell without an allowed walk?")
        y = np.maximum(-np.asarray(res.ineqlin.marginals, dtype=np.float64), 0.0)
        return y, float(res.fun)
