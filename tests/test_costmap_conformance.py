"""The costmap against costmap_2d: the hand cases of the upstream inflation tests, ported.

Upstream: ROS 1 navigation's ``costmap_2d/test/inflation_tests.cpp`` (its static map is the ``TenByTen`` map drawn
in ``costmap_2d/test/static_with_inflation_tests.cpp``) and nav2's ``nav2_costmap_2d/test/integration/
inflation_tests.cpp``, which runs the same cases with ``cost_scaling_factor`` 1 (so the costs between the inscribed
radius and the inflation radius are not all 0, as they are with ROS 1's default of 10 on 1 m cells). Their
footprints are rectangles ``+-width x +-length``; the inscribed radius is the smaller half side. Their maps are
indexed ``getCost(x, y)``; ours are ``costs[y, x]`` (row = y). ``expected`` is costmap_2d's ``computeCost``
written out here from its definition: 254 at 0 cells, 253 within the inscribed radius, else
``floor(252 exp(-k (d - r_inscribed)))``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from mobipush.planning.costmap import INSCRIBED, LETHAL, UNKNOWN, InflationConfig, inflate


def expected(distance_cells: float, resolution: float, config: InflationConfig) -> int:
    """costmap_2d's ``InflationLayer::computeCost`` for a cell ``distance_cells`` from its obstacle."""
    if distance_cells == 0:
        return LETHAL
    d = distance_cells * resolution
    if d <= config.inscribed_radius:
        return INSCRIBED
    return int((INSCRIBED - 1) * math.exp(-config.cost_scaling_factor * (d - config.inscribed_radius)))


def single_obstacle(shape: tuple[int, int], x: int, y: int) -> np.ndarray:
    occupied = np.zeros(shape, dtype=bool)
    occupied[y, x] = True
    return occupied


# Footprint 2.3 x 2.1 (inscribed 2.1), inflation radius 4.1 m, 1 m cells: testAdjacentToObstacleCanStillMove,
# testInflationShouldNotCreateUnknowns, testInflationOrderCorrectness.
SMALL = InflationConfig(inscribed_radius=2.1, inflation_radius=4.1, cost_scaling_factor=1.0)


def test_adjacent_to_an_obstacle_the_robot_can_still_move():
    costs = inflate(single_obstacle((10, 10), 0, 0), 1.0, SMALL)
    assert costs[0, 0] == LETHAL
    assert costs[0, 1] == INSCRIBED and costs[0, 2] == INSCRIBED and costs[1, 1] == INSCRIBED
    assert costs[0, 3] < INSCRIBED and costs[1, 2] < INSCRIBED
    # by hand: 252 exp(-(3 - 2.1)) = 102.5 and 252 exp(-(sqrt 5 - 2.1)) = 220.0
    assert costs[0, 3] == 102 and costs[1, 2] == 219
    assert not (costs == UNKNOWN).any()  # testInflationShouldNotCreateUnknowns


def test_inflation_reaches_whole_cells_beyond_the_radius():
    """costmap_2d inflates out to ceil(4.1 / 1) = 5 cells: the cell 5 m out costs 252 exp(-2.9) = 13.9."""
    costs = inflate(single_obstacle((10, 10), 0, 0), 1.0, SMALL)
    assert costs[0, 5] == 13 and costs[4, 3] == 13  # 5 cells along a row, and a (3, 4, 5) diagonal
    assert costs[0, 6] == 0 and costs[4, 4] == 0  # 6 and 5.66 cells: beyond the fifth
    # The case: 0.52 m at 0.05 m cells reaches 11 cells (0.55 m); a cell (10, 3) away is 0.522 m out and
    # costs 252 exp(-3 (0.522 - 0.335)) = 143.8 with the Husky's inscribed radius and k = 3.
    husky = InflationConfig(inscribed_radius=0.335, inflation_radius=0.52, cost_scaling_factor=3.0)
    assert husky.cells(0.05) == 11
    costs = inflate(single_obstacle((30, 30), 5, 5), 0.05, husky)
    assert costs[5 + 3, 5 + 10] == 143
    assert costs[5, 5 + 11] == expected(11, 0.05, husky) > 0 and costs[5, 5 + 12] == 0


def test_cost_function_along_a_row():
    """testCostFunctionCorrectness: 100 x 100 cells, an obstacle at (50, 50), inscribed 5, inflation 10.5."""
    config = InflationConfig(inscribed_radius=5.0, inflation_radius=10.5, cost_scaling_factor=1.0)
    costs = inflate(single_obstacle((100, 100), 50, 50), 1.0, config)
    for i in range(0, 6):
        for x, y in ((50 + i, 50), (50 - i, 50), (50, 50 + i), (50, 50 - i)):
            assert costs[y, x] >= INSCRIBED
    along = [int(costs[50, 50 + i]) for i in range(6, 12)]
    assert along == [expected(i, 1.0, config) for i in range(6, 12)]
    assert along == [92, 34, 12, 4, 1, 0]  # floor(252 exp(-(i - 5))), by hand


def test_inflation_order_never_underestimates_a_cost():
    """testInflationOrderCorrectness: two diagonal obstacles; every cell within the inflation's cells of either
    costs at least what that obstacle alone gives it."""
    occupied = single_obstacle((10, 10), 4, 4) | single_obstacle((10, 10), 5, 5)
    costs = inflate(occupied, 1.0, SMALL)
    ys, xs = np.mgrid[0:10, 0:10]
    for sx, sy in ((4, 4), (5, 5)):
        dist = np.hypot(xs - sx, ys - sy)
        for y, x in zip(*np.nonzero(dist <= SMALL.cells(1.0))):
            assert costs[y, x] >= expected(float(dist[y, x]), 1.0, SMALL), (x, y)


def test_unknown_space_is_kept_unless_inscribed_or_asked():
    """nav2's testInflationInUnknown: a 9 x 9 map, unknown but for an obstacle at its centre. With
    ``inflate_unknown`` every cell within 5 cells takes its cost and only the 4 corners (5.66 cells out) stay
    unknown; without it (the default) only the 13 cells within the inscribed 2.1 cells are no longer unknown."""
    occupied = single_obstacle((9, 9), 4, 4)
    unknown = ~occupied
    overwrite = InflationConfig(2.1, 4.1, 1.0, inflate_unknown=True)
    assert int((inflate(occupied, 1.0, overwrite, unknown=unknown) == UNKNOWN).sum()) == 4
    kept = inflate(occupied, 1.0, SMALL, unknown=unknown)
    assert int((kept == UNKNOWN).sum()) == 81 - 13
    assert kept[4, 6] == INSCRIBED and kept[4, 7] == UNKNOWN  # 2 cells out: inscribed; 3 cells: 102, not kept


# TenByTen (costmap_2d/test/static_with_inflation_tests.cpp), row y = 0 first.
TEN_BY_TEN = np.array([[c == "#" for c in row] for row in (
    ".......###",
    ".......###",
    "...###....",
    "..........",
    "..........",
    "....#..###",
    "....#..###",
    ".......###",
    "..........",
    "..........",
)])
UNIT = InflationConfig(inscribed_radius=1.0, inflation_radius=1.0, cost_scaling_factor=1.0)  # 1 x 1 footprint


def test_static_map_inflation_and_added_obstacles():
    """testInflation: the static map, then obstacles added one after another (each map re-inflated whole)."""
    occupied = TEN_BY_TEN.copy()
    costs = inflate(occupied, 1.0, UNIT)
    assert int((costs == LETHAL).sum()) == 20 and int((costs == INSCRIBED).sum()) == 28

    def add(x: int, y: int) -> np.ndarray:
        occupied[y, x] = True
        return inflate(occupied, 1.0, UNIT)

    costs = add(0, 0)  # it and its two free neighbours
    assert int((costs >= INSCRIBED).sum()) == 51
    costs = add(2, 0)  # it and two more neighbours: (1, 0) was inscribed already
    assert int((costs >= INSCRIBED).sum()) == 54
    costs = add(1, 9)
    assert costs[9, 1] == LETHAL and costs[9, 0] == INSCRIBED and costs[9, 2] == INSCRIBED
    costs = add(0, 9)  # an obstacle overwrites its inflated cost
    assert costs[9, 0] == LETHAL


def test_inflated_cells_do_not_become_obstacles():
    """testInflation2: an L of three obstacles on the static map; the cells next to it are inscribed, not lethal."""
    occupied = TEN_BY_TEN.copy()
    for x, y in ((1, 1), (2, 1), (2, 2)):
        occupied[y, x] = True
    costs = inflate(occupied, 1.0, UNIT)
    assert costs[3, 2] == INSCRIBED and costs[3, 3] == INSCRIBED


def test_inflation_from_an_empty_map():
    """testInflation3: footprint 1.75 x 1 (inscribed 1), inflation 3; an empty map has no cost, one obstacle
    gives 29 cells with a cost (all within 3 cells), 1 lethal and 4 inscribed."""
    config = InflationConfig(inscribed_radius=1.0, inflation_radius=3.0, cost_scaling_factor=1.0)
    empty = inflate(np.zeros((10, 10), dtype=bool), 1.0, config)
    assert not empty.any()
    costs = inflate(single_obstacle((10, 10), 5, 5), 1.0, config)
    assert int((costs != 0).sum()) == 29
    assert int((costs == LETHAL).sum()) == 1 and int((costs == INSCRIBED).sum()) == 4


def test_inflate_unknown_must_be_a_flag():
    with pytest.raises(Exception, match="inflate_unknown"):
        InflationConfig(inflate_unknown="yes")  # type: ignore[arg-type]
