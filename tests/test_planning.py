"""Planning maps: grid frames and the costmap_2d formula against hand-computed cells."""

import math
from dataclasses import dataclass

import numpy as np
import pytest

from mobipush.errors import InputError
from mobipush.planning.costmap import (
    INSCRIBED,
    LETHAL,
    UNKNOWN,
    Costmap,
    InflationConfig,
    inflate,
    rasterize_rectangles,
    to_occupancy_grid,
)
from mobipush.planning.grid import GridSpec


@dataclass
class Box:
    center: tuple[float, float]
    size: tuple[float, float]
    yaw: float = 0.0


def test_grid_cells_and_world_round_trip():
    grid = GridSpec((-1.0, -0.5), 0.1, (10, 20))
    assert grid.extent == pytest.approx((-1.0, 1.0, -0.5, 0.5))
    assert grid.to_cell((-0.95, -0.45)).tolist() == [0, 0] and grid.to_cell((0.99, 0.49)).tolist() == [9, 19]
    cells = np.array([[0, 0], [3, 7], [9, 19]])
    assert np.array_equal(grid.to_cell(grid.to_world(cells)), cells)
    assert grid.to_world([2, 5]) == pytest.approx([-0.45, -0.25])
    assert grid.contains([[0, 0], [10, 0], [-1, 3]]).tolist() == [True, False, False]
    covering = GridSpec.covering((0.0, 10.0), (-3.0, 3.0), 0.05)
    assert covering.shape == (120, 200)
    with pytest.raises(InputError, match="resolution"):
        GridSpec((0.0, 0.0), 0.0, (2, 2))


def test_rectangles_rasterise_by_cell_centre():
    grid = GridSpec((0.0, 0.0), 0.1, (11, 11))
    square = rasterize_rectangles(grid, [Box((0.55, 0.55), (0.2, 0.2))])
    assert square.sum() == 9 and square[4:7, 4:7].all()
    diamond = rasterize_rectangles(grid, [Box((0.55, 0.55), (0.3, 0.3), math.pi / 4)])
    # a 0.3 m square turned 45 deg holds the centre cell and the cells within 0.212 m along the axes
    assert diamond[5, 5] and diamond[5, 7] and diamond[7, 5] and not diamond[7, 7] and diamond.sum() == 13


def test_inflation_matches_costmap_2d_by_hand():
    occupied = np.zeros((11, 11), dtype=bool)
    occupied[5, 5] = True
    costs = inflate(occupied, 0.1, InflationConfig(inscribed_radius=0.15, inflation_radius=0.45,
                                                   cost_scaling_factor=2.0))
    assert costs[5, 5] == LETHAL
    assert costs[5, 6] == INSCRIBED and costs[6, 6] == INSCRIBED  # 0.1 and 0.141 m: inside 0.15 m
    assert costs[5, 7] == 228  # 252 exp(-2 (0.2 - 0.15)) = 228.0
    assert costs[7, 7] == 193  # d = 0.283: 252 exp(-0.2657) = 193.2
    assert costs[5, 9] == 152  # d = 0.4: 252 exp(-0.5) = 152.8
    assert costs[5, 10] == 125  # d = 0.5: beyond 0.45 m but within ceil(4.5) = 5 cells (costmap_2d): 125.1
    assert costs[0, 0] == 0


def test_occupancy_grid_translation_and_unknown():
    assert to_occupancy_grid(np.array([0, 1, 228, 252, 253, 254, 255])).tolist() == [0, 1, 88, 98, 99, 100, -1]
    unknown = np.zeros((3, 3), dtype=bool)
    unknown[0, 0] = True
    occupied = np.zeros((3, 3), dtype=bool)
    occupied[2, 2] = True
    costs = inflate(occupied, 0.1, InflationConfig(0.1, 0.15, 1.0), unknown=unknown)
    assert costs[0, 0] == UNKNOWN and costs[2, 2] == LETHAL and costs[2, 1] == INSCRIBED


def test_costmap_lookup_and_message():
    grid = GridSpec((0.0, 0.0), 0.1, (10, 10))
    costmap = Costmap.from_rectangles(grid, [Box((0.5, 0.5), (0.2, 0.2))], InflationConfig(0.1, 0.3, 3.0))
    assert costmap.cost_at([[0.5, 0.5], [5.0, 5.0], [0.05, 0.95]]).tolist() == [LETHAL, LETHAL, 0]
    message = costmap.message_data()
    assert message["width"] == 10 and message["height"] == 10 and len(message["data"]) == 100
    assert message["data"][5 * 10 + 5] == 100 and min(message["data"]) == 0
    with pytest.raises(InputError, match="inflation_radius"):
        InflationConfig(inscribed_radius=0.5, inflation_radius=0.2)


# ----------------------------------------------------------------------------- Voronoi diagram and A*
from mobipush.planning.voronoi import PlanningError, plan_path, voronoi_graph  # noqa: E402

ROOM = GridSpec((0.0, 0.0), 0.05, (40, 60))  # 3 x 2 m, its border a wall
BLOCK = Box((1.5, 0.6), (0.6, 1.2))  # rises from the floor to y = 1.2, leaving a 0.8 m gap above it
SMALL_ROBOT = InflationConfig(inscribed_radius=0.1, inflation_radius=0.3, cost_scaling_factor=3.0)


def test_voronoi_diagram_is_thin_and_midway_between_obstacles():
    costmap = Costmap.from_rectangles(ROOM, [BLOCK], SMALL_ROBOT)
    vor = voronoi_graph(costmap)
    x, y = ROOM.centres()
    above = vor.mask & (np.abs(x - 1.5) < 0.2)  # over the block: halfway between its top (1.2) and the wall (2.0)
    assert above.any() and np.allclose(y[above], 1.6, atol=0.05)
    assert above.sum(axis=0).max() == 1  # one cell wide
    assert not (vor.mask & costmap.occupied).any()
    # cell (20, 10), centre (0.525, 1.025): 0.55 m from the centre of the border cell beyond x = 0
    assert vor.clearance[20, 10] == pytest.approx(0.55)


def test_the_voronoi_grid_and_the_path_are_the_same_every_time():
    """scikit-image's medial axis breaks ties at random unless seeded; suite episodes must not depend on it."""
    grid = GridSpec((0.0, -1.5), 0.05, (60, 80))  # a symmetric room: ties everywhere
    costmap = Costmap.from_rectangles(grid, [Box((2.0, 0.0), (0.4, 0.4))], SMALL_ROBOT)
    first = voronoi_graph(costmap)
    paths = [plan_path(costmap, (0.4, 0.0), (3.6, 0.0), voronoi_graph(costmap)) for _ in range(5)]
    assert all(np.array_equal(voronoi_graph(costmap).mask, first.mask) for _ in range(5))
    assert all(np.array_equal(p, paths[0]) for p in paths)


def test_a_star_path_goes_through_the_gap_and_keeps_clear():
    costmap = Costmap.from_rectangles(ROOM, [BLOCK], SMALL_ROBOT)
    path = plan_path(costmap, (0.3, 0.3), (2.7, 0.3))
    assert path[0] == pytest.approx([0.3, 0.3]) and path[-1] == pytest.approx([2.7, 0.3])
    over = path[np.abs(path[:, 0] - 1.5) < 0.25]
    assert len(over) and over[:, 1].min() > 1.4  # over the block, in the middle of the gap
    assert np.all(costmap.cost_at(path) < INSCRIBED)
    steps = np.hypot(*np.diff(path, axis=0).T)
    assert steps.max() <= 0.05 * math.sqrt(2) + 1e-9  # no jumps


def test_goals_in_obstacles_or_out_of_reach_are_refused():
    costmap = Costmap.from_rectangles(ROOM, [BLOCK], SMALL_ROBOT)
    with pytest.raises(PlanningError, match="goal .* inside an obstacle"):
        plan_path(costmap, (0.3, 0.3), (1.5, 0.6))
    with pytest.raises(PlanningError, match="off the map"):
        plan_path(costmap, (0.3, 0.3), (5.0, 0.3))
    walled = Costmap.from_rectangles(ROOM, [Box((1.5, 1.0), (0.2, 2.0))], SMALL_ROBOT)  # a wall across the room
    with pytest.raises(PlanningError, match="cannot be reached"):
        plan_path(walled, (0.3, 0.3), (2.7, 0.3))


# ----------------------------------------------------------------------------- the pushing corridor
from mobipush.planning.corridor import build_corridor  # noqa: E402


def test_corridor_normalisation_on_a_straight_path():
    grid = GridSpec((0.0, -1.0), 0.05, (40, 80))  # 4 x 2 m
    costmap = Costmap.from_rectangles(grid, [Box((2.0, 0.9), (4.0, 0.2))], SMALL_ROBOT)  # a wall at y = 0.8..1.0
    path = np.stack([np.linspace(0.5, 3.5, 61), np.zeros(61)], axis=1)
    corridor = build_corridor(costmap, path)
    # y = 0 falls in the cell centred at 0.025; the wall's edge is at 0.8 (its cells' centres from 0.825 on):
    # every circle away from the map's ends (x = 0 and 4, borders too) has radius 0.775 m
    middle = np.abs(corridor.path[:, 0] - 2.0) < 0.9
    assert corridor.radii[middle] == pytest.approx(np.full(middle.sum(), 0.775))
    assert corridor.radii[0] == pytest.approx(0.525)  # x = 0.5 falls in the cell centred at 0.525: 0.525 from x = 0
    r = 0.775
    assert corridor.normalized_at([[2.0, 0.0], [2.0, 0.5 * r], [2.0, -r], [2.0, -0.9]]) == pytest.approx(
        [0.0, 0.5, 1.0, 0.9 / r], abs=0.05)  # to the grid's interpolation (half a cell off the path: 0.046)
    assert corridor.contains([2.0, 0.3]) and not corridor.contains([2.0, -0.95])
    # beyond the path's end the circles' distance grows: outside after one radius
    assert corridor.normalized_at([3.5 + 1.5 * r, 0.0]) > 1.0
    assert corridor.theta_path([1.0, 0.2], lookahead=0.5) == pytest.approx(math.atan2(-0.2, 0.5), abs=0.05)
    assert corridor.remaining_length(corridor.nearest_index([3.0, 0.0])) == pytest.approx(0.5, abs=0.05)
    with pytest.raises(InputError, match="corridor path"):
        build_corridor(costmap, np.zeros((1, 2)))


def test_corridor_along_a_planned_path_stays_in_free_space():
    costmap = Costmap.from_rectangles(ROOM, [BLOCK], SMALL_ROBOT)
    corridor = build_corridor(costmap, plan_path(costmap, (0.3, 0.3), (2.7, 0.3)))
    inside = corridor.normalized <= 1.0
    assert inside.sum() > 100 and not (inside & costmap.occupied).any()  # circles end at the clearance
    assert corridor.normalized_at(corridor.path).max() < 0.15  # 0 on the path, to the grid's interpolation


def test_the_guide_pulls_the_path_taut_inside_the_corridor():
    from mobipush.planning.corridor import resample, taut_path

    # an L-shaped polyline whose corner may be cut only where the region allows
    zigzag = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])
    assert taut_path(zigzag, lambda p: np.ones(len(p), bool)).tolist() == [[0.0, 0.0], [1.0, 1.0]]
    kept = taut_path(zigzag, lambda p: p[:, 1] <= 1.0 - p[:, 0] + 0.5)  # the corner cannot be cut all the way
    assert len(kept) == 3 and kept[0].tolist() == [0.0, 0.0] and kept[-1].tolist() == [1.0, 1.0]
    line = resample(np.array([[0.0, 0.0], [1.0, 0.0]]), 0.3)
    assert line[:, 0] == pytest.approx([0.0, 0.3, 0.6, 0.9, 1.0]) and np.all(line[:, 1] == 0)
    costmap = Costmap.from_rectangles(ROOM, [BLOCK], SMALL_ROBOT)
    corridor = build_corridor(costmap, plan_path(costmap, (0.3, 0.3), (2.7, 0.3)))
    guide_length = np.hypot(*np.diff(corridor.guide, axis=0).T).sum()
    assert guide_length < corridor.remaining_length(0) - 0.2  # the zigzags of the Voronoi path are gone
    assert corridor.normalized_at(corridor.guide).max() <= 0.5 + 0.05  # and it keeps to the corridor's middle
    assert corridor.guide[0] == pytest.approx([0.3, 0.3]) and corridor.guide[-1] == pytest.approx([2.7, 0.3])
    target = corridor.target((0.3, 0.3), 0.5)
    assert np.hypot(*(target - [0.3, 0.3])) == pytest.approx(0.5, abs=0.06)  # 0.5 m along the guide
    # with a clearance asked of it, the guide cuts corners only that far from the block and the walls
    from mobipush.planning.costmap import clearance

    roomy = build_corridor(costmap, plan_path(costmap, (0.3, 0.3), (2.7, 0.3)), guide_clearance=0.25)
    distance = clearance(costmap.occupied, ROOM.resolution)
    cells = ROOM.to_cell(roomy.guide)
    off_path = np.array([np.hypot(*(roomy.path - g).T).min() > 0.05 for g in roomy.guide])
    assert off_path.any() and distance[cells[off_path, 0], cells[off_path, 1]].min() >= 0.25 - 0.05
    plain = ROOM.to_cell(corridor.guide)
    assert distance[plain[:, 0], plain[:, 1]].min() < 0.2  # the plain guide cut closer past the block


def test_the_planner_reroutes_round_the_other_side_and_keeps_its_corridor_where_it_cannot_plan():
    from mobipush.control.corridor_planner import CorridorPlanner

    grid = GridSpec((0.0, -1.5), 0.05, (60, 80))  # 4 x 3 m, a post in the middle: two equal ways round it
    costmap = Costmap.from_rectangles(grid, [Box((2.0, 0.0), (0.4, 0.4))], SMALL_ROBOT)
    planner = CorridorPlanner(costmap, reroute_every=3, reroute_gain=0.3)
    goal = (3.6, 0.0)
    first, planned = planner.corridor_for((0.4, 0.0), goal)
    assert planned and planner.replans == 0
    side = np.sign(first.path[np.abs(first.path[:, 0] - 2.0) < 0.1, 1].mean())
    other = (1.3, -side * 0.6)  # the object has drifted to the other side of the post, inside the corridor
    assert first.contains(other)
    for _ in range(2):
        kept, planned = planner.corridor_for(other, goal)  # only every third call looks for a better way
        assert kept is first and not planned
    rerouted, planned = planner.corridor_for(other, goal)
    assert planned and planner.reroutes == 1
    assert np.sign(rerouted.path[np.abs(rerouted.path[:, 0] - 2.0) < 0.1, 1].mean()) == -side
    stuck = (2.0, side * 0.27)  # out of the new corridor, in the post's inscribed inflation: no plan from here
    assert not rerouted.contains(stuck)
    kept, planned = planner.corridor_for(stuck, goal)
    assert kept is rerouted and not planned and planner.failed_replans == 1  # the corridor stays
    with pytest.raises(InputError, match="reroute_every"):
        CorridorPlanner(costmap, reroute_every=0)


def test_a_changed_costmap_replans_the_corridor():
    from mobipush.control.corridor_planner import CorridorPlanner

    grid = GridSpec((0.0, -1.5), 0.05, (60, 80))
    open_room = Costmap.from_rectangles(grid, [], SMALL_ROBOT)
    planner = CorridorPlanner(open_room, corridor_weights=CorridorWeights(guide_clearance=0.3))  # a small room
    straight, _ = planner.corridor_for((0.4, 0.0), (3.6, 0.0))
    assert np.abs(straight.guide[:, 1]).max() < 0.05  # the guide is the straight line (the Voronoi path is not)
    assert not planner.update_costmap(Costmap.from_rectangles(grid, [], SMALL_ROBOT))  # the same scan: nothing new
    kept, planned = planner.corridor_for((0.4, 0.0), (3.6, 0.0))
    assert kept is straight and not planned
    assert planner.update_costmap(Costmap.from_rectangles(grid, [Box((2.0, 0.0), (0.4, 0.4))], SMALL_ROBOT))
    around, planned = planner.corridor_for((0.4, 0.0), (3.6, 0.0))
    assert planned and np.abs(around.path[np.abs(around.path[:, 0] - 2.0) < 0.1, 1]).min() > 0.3  # round the post


def test_a_laser_scan_marks_returns_clears_beams_and_leaves_the_rest_unknown():
    from mobipush.planning import occupancy_from_scan

    grid = GridSpec((0.0, 0.0), 0.1, (20, 20))
    angles = np.array([0.0, math.pi / 2, math.pi / 4])
    ranges = np.array([1.0, np.inf, 0.5])  # a wall 1 m ahead, nothing to the left, a return at 45 deg
    occupied, unknown = occupancy_from_scan(grid, (0.55, 0.55, 0.0), angles, ranges, max_range=1.2)
    assert occupied[5, 15] and occupied[9, 9] and occupied.sum() == 2  # (1.55, 0.55) and (0.904, 0.904)
    assert not unknown[5, 10] and not unknown[15, 5]  # crossed by the first and the second beam
    assert unknown[15, 15] and unknown[0, 19]  # no beam there
    costs = inflate(occupied, grid.resolution, SMALL_ROBOT, unknown=unknown)
    assert costs[5, 15] == LETHAL and costs[15, 15] == UNKNOWN
    with pytest.raises(InputError, match="scan angles"):
        occupancy_from_scan(grid, (0.5, 0.5, 0.0), angles, ranges[:2], max_range=1.2)


# ----------------------------------------------------------------------------- corridor cost terms (eq 4.16-4.18)
import torch  # noqa: E402

from mobipush.control.corridor_cost import CorridorWeights, FieldSampler, corridor_cost  # noqa: E402


def test_field_sampler_is_bilinear_between_cell_centres():
    grid = GridSpec((-1.0, 2.0), 0.1, (20, 30))
    x, y = grid.centres()
    sampler = FieldSampler(np.stack([x, 2 * y + 1]), grid.origin, grid.resolution)
    points = torch.tensor([[[0.03, 2.51], [1.234, 3.3]], [[-0.5, 2.95], [0.0, 3.0]]])
    out = sampler(points)
    assert out.shape == (2, 2, 2)
    assert torch.allclose(out[0], points[..., 0], atol=1e-5) and torch.allclose(out[1], 2 * points[..., 1] + 1, atol=1e-5)
    assert sampler(torch.tensor([[5.0, 2.5]]))[0, 0] == pytest.approx(x.max(), abs=1e-5)  # off the map: the border


def _state(robot_xy, robot_theta, obj_xy, obj_theta):
    s = torch.zeros(14)
    s[0:3] = torch.tensor([*robot_xy, robot_theta])
    s[5:8] = torch.tensor([*obj_xy, obj_theta])
    s[12:14] = torch.tensor(obj_xy)
    return s


def test_corridor_cost_terms_by_hand():
    costmap = Costmap.from_rectangles(ROOM, [BLOCK], SMALL_ROBOT)
    goal = (2.7, 0.3)
    path = plan_path(costmap, (0.3, 0.3), goal)
    weights = CorridorWeights(path_distance=7.0, path_terminal=9.0, c9_robot_corridor=1.0, c10_object_corridor=2.0,
                              c11_path_angle=3.0, collision=100.0, lookahead=0.5, collision_margin=0.05,
                              costmap_factor=0.0, max_radius=0.0)
    corridor = build_corridor(costmap, path)
    cost = corridor_cost(goal, costmap, corridor, corridor_weights=weights)
    on_path = path[len(path) // 2]  # over the block, in the gap
    heading = corridor.theta_path(on_path, 0.5)
    states = torch.stack([
        _state((0.6, 0.8), 0.0, on_path, heading),  # object on the path, facing along it; robot clear of the block
        _state((1.5, 0.6), 0.0, on_path, heading + math.pi / 2),  # robot inside the block, object turned 90 deg
        _state((0.3, 0.3), 0.0, (0.3, 0.3), 0.0),  # at the start
    ]).float()
    terms = cost.terms(states, torch.zeros(3, 2))
    assert terms["object_corridor"][0] < 0.15 * 2.0  # M ~ 0 on the path
    assert terms["angle"][0] < 0.1 and terms["angle"][1] == pytest.approx(3.0 * math.pi / 2, rel=0.1)
    assert terms["collision"].tolist() == [0.0, 100.0, 0.0]
    # the footprint counts, not only the centre: the robot 0.45 m left of the block faces it with its bumper
    beside = _state((1.2 - 0.45, 0.6), 0.0, (0.3, 1.6), 0.0).float()[None]
    assert cost.terms(beside, torch.zeros(1, 2))["collision"].item() == 100.0
    to_go = terms["distance"] / 7.0  # path_distance, not the free cost's c_distance
    assert to_go[2] > 2.4 + 0.8  # round the block: far longer than the 2.4 m straight line through it
    # the taut string round the block inflated by the 0.1 m inscribed radius: (0.3, 0.3) -> (1.1, 1.3) ->
    # (1.9, 1.3) -> (2.7, 0.3), 1.281 + 0.8 + 1.281 = 3.36 m
    assert float(to_go[2]) == pytest.approx(3.36, abs=0.1)
    assert cost.terminal_cost(_state(goal, 0.0, goal, 0.0).float()) < 0.1 * 9.0
    assert float(cost.terminal_cost(states[2])) == pytest.approx(9.0 * 3.36, abs=0.9)  # path_terminal, not C8
    batch = states[:, None, :].expand(3, 4, 14)  # (K, T, 14) as inside the engine
    assert cost.running_cost(batch, torch.zeros(3, 4, 2)).shape == (3, 4)
    with pytest.raises(InputError, match="one goal"):
        cost.set_goal((1.0, 1.0))


def test_the_cost_to_go_runs_inside_the_corridor_and_weighs_the_costmap():
    from mobipush.control.corridor_cost import corridor_fields
    from mobipush.planning.corridor import Corridor, normalized_corridor

    grid = GridSpec((0.0, -1.5), 0.05, (60, 80))
    costmap = Costmap.from_rectangles(grid, [Box((2.0, 0.0), (0.4, 0.4))], SMALL_ROBOT)
    # a corridor hand-made round the post's top only: the way below is as short but outside the corridor
    path = np.array([[0.4, 0.0], [2.0, 0.8], [3.6, 0.0]])
    path = np.concatenate([np.linspace(path[0], path[1], 40), np.linspace(path[1], path[2], 40)[1:]])
    radii = np.full(len(path), 0.5)
    corridor = Corridor(path, radii, grid, normalized_corridor(grid, path, radii))
    to_go = corridor_fields(costmap, corridor, (3.6, 0.0), CorridorWeights(costmap_factor=0.0))[2]
    row = lambda y: grid.to_cell((2.0, y))[0]  # noqa: E731
    col = grid.to_cell((2.0, 0.0))[1]
    over, under = to_go[row(0.8), col], to_go[row(-0.8), col]
    # along the corridor, in the grid's 8-neighbour metric: 1.6 + (sqrt(2) - 1) 0.8 = 1.93 m (straight: 1.79 m)
    assert over == pytest.approx(1.6 + (math.sqrt(2) - 1) * 0.8, abs=0.05)
    assert under > over + 0.1  # below the post is outside: the nearest corridor cell's value plus the way to it
    weighted = corridor_fields(costmap, corridor, (3.6, 0.0), CorridorWeights(costmap_factor=3.0))[2]
    assert weighted[row(0.8), col] == pytest.approx(over)  # its way to the goal crosses no inflated cell
    near = row(0.4)  # 0.2 m above the post's edge, in its inflation (inside the corridor)
    assert 0 < costmap.costs[near, col] < INSCRIBED and weighted[near, col] > to_go[near, col] + 0.05


def test_route_scores_add_the_turn_from_the_heading_to_the_length():
    from mobipush.planning.route import initial_direction, route_score

    path = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])  # 2 m, straight on for the first 1 m
    assert initial_direction(path, 1.0) == pytest.approx(0.0)
    assert initial_direction(path, 1.5) == pytest.approx(math.pi / 4)  # to (1, 1), the next point past 1.5 m
    assert route_score(path, None) == pytest.approx(2.0)
    assert route_score(path, 0.5, heading_weight=2.0, probe=1.0) == pytest.approx(2.0 + 2.0 * 0.5)
    assert route_score(path, -3.0, heading_weight=1.0, probe=1.0) == pytest.approx(2.0 + 3.0)
    assert route_score(path, 3.0, heading_weight=0.0, probe=1.0) == pytest.approx(2.0)
    assert initial_direction(np.zeros((3, 2)), 1.0) is None


def test_the_way_round_a_post_follows_the_object_heading():
    from mobipush.control.corridor_planner import CorridorPlanner
    from mobipush.planning.route import plan_route, route_score, straight_clearance

    grid = GridSpec((0.0, -1.5), 0.05, (60, 80))  # 4 x 3 m, a post in the middle: two equal ways round it
    costmap = Costmap.from_rectangles(grid, [Box((2.0, 0.0), (0.4, 0.4))], SMALL_ROBOT)
    start, goal = (0.4, 0.0), (3.6, 0.0)

    def side(path):
        return np.sign(path[np.abs(path[:, 0] - 2.0) < 0.1, 1].mean())

    shortest = plan_path(costmap, start, goal)
    assert np.array_equal(plan_route(costmap, start, goal, heading=None), shortest)
    assert np.array_equal(plan_route(costmap, start, goal, heading=0.4, heading_weight=0.0), shortest)
    for heading in (0.4, -0.4):
        way = plan_route(costmap, start, goal, heading=heading, probe_clearance=0.3)  # a small robot's room
        assert side(way) == np.sign(heading)
        assert np.allclose(way[0], start) and np.allclose(way[-1], goal)
        assert route_score(way, heading) <= route_score(shortest, heading)
    # the planner hands the object's heading to the route: a corridor round the side the object points to
    # the straight start keeps its clearance: 0.3 m short of the post's face at x = 1.8 m (to a cell), off the map 0
    vor = voronoi_graph(costmap)
    assert straight_clearance(vor, grid, start, (1.5, 0.0)) == pytest.approx(0.3, abs=0.051)
    assert straight_clearance(vor, grid, start, (-1.0, 0.0)) == 0.0
    assert np.array_equal(plan_route(costmap, start, goal, heading=0.4, probe_clearance=5.0), shortest)
    planner = CorridorPlanner(costmap, corridor_weights=CorridorWeights(guide_clearance=0.3))
    up, _ = planner.corridor_for(start, goal, 0.4)
    planner.clear()
    down, _ = planner.corridor_for(start, goal, -0.4)
    assert side(up.path) == 1 and side(down.path) == -1
    with pytest.raises(InputError, match="heading_weight"):
        CorridorPlanner(costmap, heading_weight=-1.0)


def test_c11_weakens_away_from_obstacles_as_set():
    from mobipush.control.corridor_cost import FIELDS, corridor_fields

    grid = GridSpec((0.0, -2.0), 0.05, (80, 160))  # 8 x 4 m, one post at its left end
    costmap = Costmap.from_rectangles(grid, [Box((0.2, 0.0), (0.2, 0.2))], SMALL_ROBOT)
    corridor = build_corridor(costmap, np.array([[1.0, 1.0], [7.5, 1.0]]))
    weights = CorridorWeights(c11_path_angle=30.0, c11_open_space=10.0, open_clearance=3.0)
    c11 = corridor_fields(costmap, corridor, (7.5, 1.0), weights)[FIELDS.index("c11")]

    def at(x):  # C11 at the cell centre nearest (x, 0): the post's right edge is at x = 0.3 m
        r, c = grid.to_cell((x, 0.0))
        return float(c11[r, c])

    assert at(1.0) == pytest.approx(30.0)  # 0.7 m out: within open_clearance / 2, full C11
    assert at(2.55) == pytest.approx(30.0 - 20.0 * (2.25 - 1.5) / 1.5, abs=0.8)  # half way: 20 (a cell is 0.7)
    assert at(4.0) == pytest.approx(10.0) and at(7.0) == pytest.approx(10.0)  # 3 m or more out: the open value
    plain = corridor_fields(costmap, corridor, (7.5, 1.0), CorridorWeights())[FIELDS.index("c11")]
    assert np.all(plain == 30.0)  # by default C11 is the same everywhere
