"""The route bound's master LP: the optimum of the covering LP over the allowed columns, though each solve
works on the active ones only."""

from __future__ import annotations

import numpy as np

from uavmission.experiment.route_master import Master


def test_master_solves_a_known_covering_lp() -> None:
    """Three cells, the three walks of two cells each: the optimum is 1.5 (each walk half), duals 0.5."""
    m = Master(3)
    m.add(np.eye(3))
    m.add(np.array([[1.0, 0.0, 1.0], [1.0, 1.0, 0.0], [0.0, 1.0, 1.0]]))
    y, value = m.solve()
    assert m.complete
    assert value == 1.5
    assert np.allclose(y, 0.5)


def test_master_once_complete_is_optimal_over_all_allowed_columns() -> None:
    """Many random walks added in batches, some disallowed: once a solve says it is complete, its duals
    price every allowed column at >= 0 (dual feasible) and sum to the value (so both are optimal for the
    LP over all the allowed columns, not only the active ones), and no disallowed column changes it."""
    rng = np.random.default_rng(7)
    rows = 40
    m = Master(rows, keep=0.5)  # a small working set, so that columns are trimmed and brought back
    a = np.eye(rows)
    m.add(a)
    for _ in range(12):
        new = (rng.random((rows, 30)) < 0.15).astype(np.float64)
        m.add(new)
        a = np.hstack([a, new])
        mask = np.ones(m.columns, dtype=bool)
        mask[rows:] = rng.random(m.columns - rows) < 0.7
        m.allow(mask)
        for _ in range(50):
            y, value = m.solve()
            if m.complete:
                break
        assert m.complete
        assert (1.0 - y @ a[:, mask] >= -1e-7).all()
        assert abs(float(y.sum()) - value) <= 1e-7 * max(1.0, value)
