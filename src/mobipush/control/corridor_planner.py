"""Keeps a pushing corridor for the controller: plans it for a goal, replans when the object leaves it, when a
shorter way opens from where the object is, or when the costmap changes (a new scan).

Where the object can go round an obstacle either way, the way is chosen for the object's heading as well as for
its length (:mod:`mobipush.planning.route`)."""

from __future__ import annotations

import numpy as np

from mobipush.control.corridor_cost import ROBOT_FOOTPRINT, CorridorWeights, corridor_cost
from mobipush.control.push_cost import PushCost, PushCostWeights
from mobipush.control.shell import ControllerShell
from mobipush.core.episode import checked_goal
from mobipush.errors import InputError
from mobipush.planning.corridor import Corridor, build_corridor
from mobipush.planning.costmap import Costmap
from mobipush.planning.route import HEADING_PROBE, HEADING_WEIGHT, plan_route, route_score
from mobipush.planning.voronoi import PlanningError, VoronoiGraph, voronoi_graph


class CorridorPlanner:
    """Plans the corridor of section 4.1.3 on a costmap and gives the controller its cost.

    Args:
        costmap: the inflated costmap (a scene's, or a scan's).
        weights: eq 4.8-4.15's weights.
        corridor_weights: C9-C11 and the collision weight.
        replan_margin: replan once the object's ``M`` exceeds this (1: the corridor's edge).
        reroute_every: this many calls after the last plan (10: a second at 10 Hz), and as often again after
            that, the way from the object's position is planned afresh ...
        reroute_gain: ... and taken when it scores (:func:`route_score`) this much [m] better than what is left
            of the current one: a box that drifts to the other side of an obstacle is pushed round that side
            (0 turns this off).
        heading_weight: a way's score adds this [m/rad] per radian its first ``heading_probe`` metres turn from
            the object's heading, where the heading is given (0: the shortest way, whatever the heading).
        heading_probe: how far along a way its initial direction is taken [m]; a way that starts by pushing
            this far straight along the heading (half as far where that would pass closer than the corridor
            guide's clearance to an obstacle) is planned beside the shortest one.
        device: where the cost's fields live.
    """

    def __init__(self, costmap: Costmap, weights: PushCostWeights | None = None,
                 corridor_weights: CorridorWeights | None = None, replan_margin: float = 1.0,
                 reroute_every: int = 10, reroute_gain: float = 0.5, heading_weight: float = HEADING_WEIGHT,
                 heading_probe: float = HEADING_PROBE, device: str = "cpu",
                 footprint: tuple[tuple[float, float], ...] = ROBOT_FOOTPRINT):
        if reroute_every < 1 or not (np.isfinite(reroute_gain) and reroute_gain >= 0):
            raise InputError(f"reroute_every={reroute_every} must be >= 1 and reroute_gain={reroute_gain} >= 0")
        if not (np.isfinite(heading_weight) and heading_weight >= 0 and np.isfinite(heading_probe)
                and heading_probe > 0):
            raise InputError(f"heading_weight={heading_weight} must be >= 0 and heading_probe={heading_probe} > 0")
        self.costmap = costmap
        self.weights, self.corridor_weights = weights, corridor_weights or CorridorWeights()
        self.replan_margin, self.device, self.footprint = replan_margin, device, footprint
        self.reroute_every, self.reroute_gain = reroute_every, reroute_gain
        self.heading_weight, self.heading_probe = heading_weight, heading_probe
        self.voronoi: VoronoiGraph = voronoi_graph(costmap)
        self.corridor: Corridor | None = None
        self.cost: PushCost | None = None
        self._goal = np.full(2, np.nan)
        self._calls = 0
        self.replans = 0
        self.reroutes = 0
        self.failed_replans = 0

    def sibling(self) -> CorridorPlanner:
        """A planner on the same costmap and settings with its own corridor state (another episode in a
        batch)."""
        return CorridorPlanner(self.costmap, self.weights, self.corridor_weights, self.replan_margin,
                               self.reroute_every, self.reroute_gain, self.heading_weight, self.heading_probe,
                               self.device, self.footprint)

    def settings(self) -> dict:
        """Its replanning settings, for the records of the controller that uses it."""
        return {"replan_margin": self.replan_margin, "reroute_every": self.reroute_every,
                "reroute_gain": self.reroute_gain}

    def clear(self) -> None:
        """Forget the corridor (a new episode)."""
        self.corridor, self.cost, self._calls = None, None, 0
        self.replans = self.reroutes = self.failed_replans = 0

    def update_costmap(self, costmap: Costmap) -> bool:
        """Take a new costmap (a new scan); if its costs differ, the corridor is replanned at the next call.
        Returns whether they differed."""
        if costmap.grid == self.costmap.grid and np.array_equal(costmap.costs, self.costmap.costs):
            return False
        self.costmap, self.voronoi = costmap, voronoi_graph(costmap)
        self.corridor, self.cost, self._calls = None, None, 0
        self._goal = np.full(2, np.nan)
        self.replans += 1
        return True

    def _score(self, path: np.ndarray, heading: float | None) -> float:
        return route_score(path, heading, self.heading_weight, self.heading_probe)

    def _remaining_score(self, object_xy: np.ndarray, heading: float | None) -> float:
        """The score of what is left of the current path from ``object_xy`` (to its nearest point, then along
        it)."""
        i = self.corridor.nearest_index(object_xy)
        return self._score(np.vstack([object_xy, self.corridor.path[i:]]), heading)

    def route(self, object_xy, goal, heading: float | None = None) -> np.ndarray:
        """The way ``(N, 2)`` from ``object_xy`` to ``goal`` for an object heading ``heading`` [rad]
        (:func:`~mobipush.planning.route.plan_route` with this planner's weights).

        Raises:
            PlanningError: no way from ``object_xy`` (or an unreachable goal).
        """
        return plan_route(self.costmap, object_xy, goal, self.voronoi, heading, self.heading_weight,
                          self.heading_probe, probe_clearance=self.corridor_weights.guide_clearance)

    def _route_from(self, object_xy: np.ndarray, goal: np.ndarray, heading: float | None) -> np.ndarray | None:
        """A fresh way from the object, or None where there is none from there (the object's centre is in an
        obstacle's inscribed inflation, where the robot's could not be): the current corridor then stays."""
        try:
            return self.route(object_xy, goal, heading)
        except PlanningError:
            self.failed_replans += 1
            return None

    def corridor_for(self, object_xy, goal, heading: float | None = None) -> tuple[Corridor, bool]:
        """The corridor for pushing from ``object_xy`` (heading ``heading`` [rad], if known) to ``goal``, and
        whether it was (re)planned now: for a new goal, once the object is outside the corridor by more than
        ``replan_margin``, or when a fresh way scores ``reroute_gain`` better than the rest of the current one."""
        goal = np.asarray(goal, dtype=float)
        object_xy = np.asarray(object_xy, dtype=float)
        heading = None if heading is None or not np.isfinite(heading) else float(heading)
        stale = self.corridor is None or not np.array_equal(goal, self._goal)
        outside = not stale and float(self.corridor.normalized_at(object_xy)) > self.replan_margin
        self._calls += 1
        path = None
        if stale:
            path = self.route(object_xy, goal, heading)  # a goal it cannot reach: PlanningError
        elif outside:
            path = self._route_from(object_xy, goal, heading)
            self.replans += path is not None
        elif self.reroute_gain > 0 and self._calls >= self.reroute_every:
            self._calls = 0
            fresh = self._route_from(object_xy, goal, heading)
            if fresh is not None and self._score(fresh, heading) < (
                    self._remaining_score(object_xy, heading) - self.reroute_gain):
                path = fresh
                self.reroutes += 1
        if path is not None:
            self.corridor = build_corridor(self.costmap, path, max_radius=self.corridor_weights.max_radius or None,
                                           guide_clearance=self.corridor_weights.guide_clearance)
            self._goal = goal
            self.cost = None
            self._calls = 0
        return self.corridor, path is not None

    def cost_for(self, object_xy, goal, heading: float | None = None) -> tuple[PushCost, bool]:
        """The cost for pushing from ``object_xy`` to ``goal`` (with :meth:`corridor_for`'s corridor)."""
        corridor, planned = self.corridor_for(object_xy, goal, heading)
        if self.cost is None:
            self.cost = corridor_cost(goal, self.costmap, corridor, self.weights, self.corridor_weights, self.device,
                                      self.footprint)
        return self.cost, planned


FOLLOWER_LOOKAHEAD = 1.5
"""The follower's lookahead [m] for the adaptive controller, tuned with its push speed on seeds 20000-20011 of
both clutter scenes (1.0 m: 4 / 12 and 8 / 12 episodes without a collision or a lost box; 1.5 m: 10 / 12 and
12 / 12 at 0.3 m/s; the speed is now 0.4 m/s, see ``mobipush.registry.CORRIDOR_PUSH_SPEED``)."""


class CorridorFollower:
    """Any controller pushing along a corridor: it is given an intermediate target a ``lookahead`` along the
    path instead of the goal (how the thesis ran Krivic et al. between obstacles), the goal itself once the
    object is within ``lookahead`` of it. A :class:`~mobipush.core.Controller`.

    Args:
        controller: the controller to steer.
        planner: plans and replans the corridor.
        lookahead: [m].
    """

    def __init__(self, controller: ControllerShell, planner: CorridorPlanner, lookahead: float = FOLLOWER_LOOKAHEAD):
        self.controller, self.planner, self.lookahead = controller, planner, lookahead
        self.limits = controller.limits

    @property
    def diagnostics(self):
        return self.controller.diagnostics

    @property
    def last_warning(self):
        return self.controller.diagnostics.warning

    @property
    def corridor(self):
        """The corridor it follows now (None before the first call)."""
        return self.planner.corridor

    def settings(self) -> dict:
        """The steered controller's settings and the corridor's (lookahead, replanning)."""
        return {**self.controller.settings(), "corridor": {"lookahead": self.lookahead, **self.planner.settings()}}

    def reset(self, seed: int | None = None) -> None:
        self.controller.reset(seed)
        self.planner.clear()

    def act(self, state, goal) -> np.ndarray:
        goal = checked_goal(goal)
        obj = np.asarray(state.object, dtype=float)
        if obj.shape != (6,) or not np.all(np.isfinite(obj)):
            return self.controller.act(state, goal)  # its own answer to a bad state: zero and a warning
        if np.hypot(*(goal - obj[0:2])) <= self.lookahead:
            return self.controller.act(state, goal)
        corridor, _ = self.planner.corridor_for(obj[0:2], goal, obj[2])
        return self.controller.act(state, corridor.target(obj[0:2], self.lookahead))
