"""The square-wave and lawnmower tours, drawn by hand for small grids."""

from __future__ import annotations

import itertools

import pytest

from uavmission.tour import Side, canonical_dims, lawnmower, oriented_tour, square_wave, to_grid

# Each tour drawn on paper first: base S below the middle of row 0.
HAND_DRAWN = {
    # even m: row 0 leftwards from the entry, square wave up column 0 ..., row 0 back to the entry
    (2, 2): [(0, 0), (0, 1), (1, 1), (1, 0)],
    (4, 3): [(1, 0), (0, 0), (0, 1), (0, 2), (1, 2), (1, 1), (2, 1), (2, 2), (3, 2), (3, 1), (3, 0), (2, 0)],
    # odd m, even n: last two columns swept horizontally from the top down to row 1
    (3, 4): [(1, 0), (0, 0), (0, 1), (0, 2), (0, 3), (1, 3), (2, 3), (2, 2), (1, 2), (1, 1), (2, 1), (2, 0)],
    # odd x odd: (2, 1) is passed twice to reach row 0
    (3, 3): [(1, 0), (0, 0), (0, 1), (0, 2), (1, 2), (2, 2), (2, 1), (1, 1), (2, 1), (2, 0)],
    (5, 5): [
        (2, 0), (1, 0), (0, 0), (0, 1), (0, 2), (0, 3), (0, 4), (1, 4), (1, 3), (1, 2), (1, 1),
        (2, 1), (2, 2), (2, 3), (2, 4), (3, 4), (4, 4), (4, 3), (3, 3), (3, 2), (4, 2), (4, 1),
        (3, 1), (4, 1), (4, 0), (3, 0),
    ],
}  # fmt: skip


def _entry(m: int) -> int:
    return (m - 1) // 2 if m % 2 else m // 2 - 1


@pytest.mark.parametrize(("m", "n"), list(HAND_DRAWN))
def test_square_wave_matches_the_hand_drawn_tour(m: int, n: int) -> None:
    """The square wave for 2x2, 4x3, 3x4, 3x3 and 5x5 is exactly the tour drawn by hand."""
    assert square_wave(m, n, _entry(m)) == HAND_DRAWN[(m, n)]


@pytest.mark.parametrize("m", range(1, 9))
@pytest.mark.parametrize("n", range(1, 9))
def test_square_wave_visits_every_cell_with_unit_steps(m: int, n: int) -> None:
    """Every cell is visited in unit steps, only odd x odd repeats a cell, and the tour ends next to its entry."""
    tour = square_wave(m, n, _entry(m))
    assert set(tour) == {(i, j) for i in range(m) for j in range(n)}
    assert all(abs(a[0] - b[0]) + abs(a[1] - b[1]) == 1 for a, b in itertools.pairwise(tour))
    repeats = len(tour) - m * n
    assert repeats == (1 if (m % 2 == 1 and n % 2 == 1 and m >= 3 and n >= 3) else 0)
    if m >= 2 and n >= 2:
        assert tour[0] == (_entry(m), 0), "enters row 0 at the cell nearest the base"
        assert tour[-1] == (_entry(m) + 1, 0), "ends in row 0 next to the entry"


def test_lawnmower_sweeps_rows_back_and_forth() -> None:
    """The lawnmower covers row 0 left to right, row 1 right to left, and so on."""
    assert lawnmower(3, 2, 1) == [(0, 0), (1, 0), (2, 0), (2, 1), (1, 1), (0, 1)]


@pytest.mark.parametrize("side", list(Side))
def test_turned_tours_start_on_the_base_side(side: Side) -> None:
    """A tour for a base on any side covers the grid and starts in the row or column along that side."""
    m, n = 5, 4
    mc, _nc = canonical_dims(side, m, n)
    tour = oriented_tour(square_wave, side, m, n, _entry(mc))
    assert set(tour) == {(i, j) for i in range(m) for j in range(n)}
    assert all(abs(a[0] - b[0]) + abs(a[1] - b[1]) == 1 for a, b in itertools.pairwise(tour))
    first_i, first_j = tour[0]
    expected = {
        Side.SOUTH: first_j == 0,
        Side.NORTH: first_j == n - 1,
        Side.WEST: first_i == 0,
        Side.EAST: first_i == m - 1,
    }
    assert expected[side]


@pytest.mark.parametrize("side", list(Side))
def test_turns_are_bijections(side: Side) -> None:
    """The canonical-to-grid map of each side hits every grid cell exactly once."""
    m, n = 4, 3
    mc, nc = canonical_dims(side, m, n)
    cells = {to_grid(side, m, n, u, v) for u in range(mc) for v in range(nc)}
    assert cells == {(i, j) for i in range(m) for j in range(n)}
