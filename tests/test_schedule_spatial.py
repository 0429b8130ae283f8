"""``schedule.spatial`` and ``tracks.Flight``: the near pairs are every pair within the separation, and a flight
with holds is the track with those samples inserted."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from uavmission.schedule.spatial import GROUND_EPS_M, Positions, index_cell_m
from uavmission.schedule.tracks import Flight


def _cloud(seed: int, n: int, spread_m: float) -> np.ndarray:
    """Random positions in a square of ``spread_m``, some of them repeated (a drone at a stop) and some exactly
    on cell edges (multiples of 12 m), altitudes between 0 and 12 m."""
    rng = np.random.default_rng(seed)
    xyz = np.column_stack([rng.uniform(-spread_m, spread_m, (n, 2)), rng.uniform(0.0, 12.0, n)])
    if n > 4:
        xyz[rng.integers(0, n, n // 4)] = xyz[rng.integers(0, n)]
        xyz[: n // 5, :2] = np.round(xyz[: n // 5, :2] / 12.0) * 12.0
    return xyz


def _pairs(a: np.ndarray, b: np.ndarray, h_m: float, v_m: float) -> set[tuple[int, int]]:
    """By definition: every (i, j) with a[i], b[j] within h_m horizontally and v_m vertically."""
    h = np.hypot(a[:, None, 0] - b[None, :, 0], a[:, None, 1] - b[None, :, 1])
    hit = (h < h_m) & (np.abs(a[:, None, 2] - b[None, :, 2]) < v_m)
    return {(int(i), int(j)) for i, j in zip(*np.nonzero(hit), strict=True)}


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(0, 300), m=st.integers(0, 300),
       spread_m=st.sampled_from([30.0, 300.0, 3000.0]), h_m=st.sampled_from([12.0, 7.5]))  # fmt: skip
def test_near_pairs_are_every_pair_within_the_separation(
    seed: int, n: int, m: int, spread_m: float, h_m: float
) -> None:
    """Random clouds (dense and sparse, repeated points, points on cell edges, separations up to the cell): near()
    gives exactly the pairs of the all-pairs definition, sorted; near_point() every point near one position."""
    a, b = _cloud(seed, n, spread_m), _cloud(seed + 1, m, spread_m)
    pa, pb = Positions(a, 12.0), Positions(b, 12.0)
    i, j = pa.near(pb, h_m, 5.0)
    assert set(zip(i.tolist(), j.tolist(), strict=True)) == _pairs(a, b, h_m, 5.0)
    assert len(i) == len(_pairs(a, b, h_m, 5.0))
    assert list(zip(i.tolist(), j.tolist(), strict=True)) == sorted(zip(i.tolist(), j.tolist(), strict=True))
    assert pa.near(pb, h_m, 5.0)[0] is i  # asked again: kept
    if n:
        p = a[seed % n]
        want = sorted(k for _, k in _pairs(p[None, :], b, h_m, 5.0))
        assert pb.near_point(p, h_m, 5.0).tolist() == want


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(1, 300), m=st.integers(1, 300),
       spread_m=st.sampled_from([30.0, 300.0]), h_m=st.sampled_from([12.0, 7.5]))  # fmt: skip
def test_flights_on_one_ground_track_share_its_pairs_and_keep_their_own(
    seed: int, n: int, m: int, spread_m: float, h_m: float
) -> None:
    """Two flights each flown at two altitudes (a transit layer: the same x, y to within GROUND_EPS_M, another
    altitude), some pairs exactly the separation apart or a hair under it: the flights at one x, y share a ground
    track, and near() between any two of them gives exactly the pairs of the all-pairs definition."""
    rng = np.random.default_rng(seed)
    a, b = _cloud(seed, n, spread_m), _cloud(seed + 1, m, spread_m)
    k = min(n, m) // 3
    b[:k, :2] = a[:k, :2] + np.array([h_m, 0.0])  # exactly the separation apart: not near
    b[k : 2 * k, :2] = a[k : 2 * k, :2] + np.array([0.0, h_m - 1e-9])  # a hair under: near
    b[: 2 * k, 2] = a[: 2 * k, 2]

    def other_layer(xyz: np.ndarray) -> np.ndarray:
        out = xyz.copy()
        out[:, :2] += rng.uniform(-0.5, 0.5, out[:, :2].shape) * GROUND_EPS_M * rng.integers(0, 2, (len(out), 1))
        out[: len(out) // 2, 2] += 9.0
        return out

    cell = index_cell_m(h_m)
    a2, b2 = other_layer(a), other_layer(b)
    pa, pb, pa2, pb2 = (Positions(x, cell) for x in (a, b, a2, b2))
    assert pa2.ground is pa.ground and pb2.ground is pb.ground
    for x, px in ((a, pa), (a2, pa2)):
        for y, py in ((b, pb), (b2, pb2)):
            i, j = px.near(py, h_m, 5.0)
            want = _pairs(x, y, h_m, 5.0)
            assert list(zip(i.tolist(), j.tolist(), strict=True)) == sorted(want)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(1, 40), delay=st.integers(0, 5),
       holds=st.lists(st.tuples(st.integers(0, 80), st.integers(1, 4), st.integers(0, 2)), max_size=6))  # fmt: skip
def test_a_flight_with_holds_is_the_track_with_samples_inserted(
    seed: int, n: int, delay: int, holds: list[tuple[int, int, int]]
) -> None:
    """Holds inserted anywhere (before, after and inside others, the same place twice): the flight's samples are
    the track with those rows inserted, its base samples are where the base track's rows went, and its runs
    are the pad before the start and every hold."""
    xyz = _cloud(seed, n, 100.0)
    points = _cloud(seed + 7, 3, 100.0)
    f = Flight(base=Positions(xyz, 12.0), delay=delay)
    rows = [("base", k) for k in range(n)]
    for j, count, which in holds:
        j = min(j, f.length)
        f = f.hold(j, count, points[which])
        rows[j:j] = [("hold", which)] * count
    want = np.array([xyz[k] if kind == "base" else points[k] for kind, k in rows])
    pad = np.repeat(np.array([[xyz[0, 0], xyz[0, 1], 0.0]]), delay, axis=0)
    assert np.array_equal(f.placed(delay).xyz(), np.vstack([pad, want]))
    assert f.placed(delay).horizon == delay + len(rows)
    at = [delay + r for r, (kind, _) in enumerate(rows) if kind == "base"]
    assert f.placed(delay).base_samples(np.arange(n)).tolist() == at
    full = f.placed(delay).xyz()
    for a, b, p in f.placed(delay).runs():
        assert (full[a : b + 1] == p).all()
    assert sum(b - a + 1 for a, b, _ in f.placed(delay).runs()) == delay + sum(c for _, c, _ in holds)
