"""Try PushingMPPI (or, with ``--controller adaptive``, AdaptivePushing) settings on tuning seeds, away from the
evaluation seeds of the suites.

Each ``--set`` overrides one default: ``weights.<field>`` (PushCostWeights), ``pushing.<field>``
(PushingConfig), ``mppi.<field>`` (default_mppi_config) or, with ``--scene``, ``corridor.<field>``
(CorridorWeights) and ``planner.<argument>`` (CorridorPlanner's replanning and route settings); values are
JSON (``pushing.nominal_command=[0.5,0]``). The adaptive controller takes ``adaptive.<field>``
(AdaptiveConfig; between obstacles its push speed starts at the suites') and, with ``--scene``,
``follower.lookahead`` (the CorridorFollower's) and
``planner.<argument>``. ``--scene`` runs the scene's suite protocol (its goals, obstacles, limits and 90 s
timeout) with the corridor MPPI.
Prints per goal the success rate, mean accuracy, mean pushing time and the mean "creep" time (seconds of
pushing after the object first came within 3 cm of where it ended), then appends one JSON line to ``--log``.

    python benchmarks/tune_pushing.py --seeds 3000-3012 --set weights.c4_angle=10 --set pushing.stall_radius=0
    python benchmarks/tune_pushing.py --goals 2,1 --seeds 3000-3024 --set weights.c4_angle=30
    python benchmarks/tune_pushing.py --scene clutter-detour --seeds 20000-20008 --set corridor.c11_path_angle=10
    python benchmarks/tune_pushing.py --scene clutter-detour --seeds 20016-20048 --set planner.heading_weight=0
    python benchmarks/tune_pushing.py --controller adaptive --scene clutter-turn --seeds 20016-20048 \
        --set adaptive.push_speed=0.4

The README's "Tuning the controller" figures come from runs like these (seeds 3000-3011 unless noted; the
corridor's from seeds 20000 on, away from the obstacle suite's 10000-10029).
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from mobipush.core.parallel import interrupt_on_sigterm, parallel_map

THESIS_GOALS = [(3.0, 0.0), (2.0, 1.0), (4.0, 2.0), (5.5, 2.0), (3.0, -1.0), (3.0, -1.5)]
SECTIONS = ("weights", "pushing", "mppi", "corridor", "planner", "adaptive", "follower")


def parse_overrides(items: list[str]) -> dict[str, dict]:
    """``["weights.c4_angle=20", ...]`` -> ``{"weights": {"c4_angle": 20}, "pushing": {}, "mppi": {}}``."""
    out: dict[str, dict] = {s: {} for s in SECTIONS}
    for item in items:
        key, sep, value = item.partition("=")
        section, dot, name = key.partition(".")
        if not sep or not dot or section not in SECTIONS:
            raise SystemExit(f"--set {item!r}: use SECTION.NAME=VALUE with SECTION one of {', '.join(SECTIONS)}")
        parsed = json.loads(value)
        out[section][name] = tuple(parsed) if isinstance(parsed, list) else parsed
    return out


def run_case(overrides: dict[str, dict], goal: tuple[float, float], seed: int, scene: str | None = None,
             controller: str = "mppi", obj: str = "box") -> dict:
    """One protocol episode with the overridden ``controller`` (``mppi`` or ``adaptive``; in a worker
    process), pushing ``obj`` (the MPPI with that object's own shipped model, as ``mobipush push`` does)."""
    import warnings

    import torch

    from mobipush.control.corridor_cost import CorridorWeights
    from mobipush.control.corridor_planner import CorridorPlanner
    from mobipush.control.push_cost import PushCostWeights
    from mobipush.control.pushing import PushingConfig, PushingMPPI, default_mppi_config
    from mobipush.experiments import run_episode
    from mobipush.experiments.suites import load_suite
    from mobipush.models.resolve import load_model
    from mobipush.objects import parse_object_spec
    from mobipush.planning import scene_costmap
    from mobipush.scenes import load_scene
    from mobipush.world import Scenario

    torch.set_num_threads(1)
    warnings.simplefilter("ignore", RuntimeWarning)
    weights = PushCostWeights(**overrides["weights"])
    planner, scenario, protocol, limits = None, Scenario(obj=obj), None, "sim"
    if scene is not None:
        spec, suite = load_scene(scene), load_suite(scene)
        planner = CorridorPlanner(scene_costmap(spec), weights, CorridorWeights(**overrides["corridor"]),
                                   **overrides["planner"])
        scenario, protocol, limits = suite.scenario(obj), suite.protocol(), suite.limits
    if controller == "adaptive":
        from mobipush.control.adaptive import AdaptiveConfig, AdaptivePushing
        from mobipush.control.corridor_planner import FOLLOWER_LOOKAHEAD, CorridorFollower
        from mobipush.registry import CORRIDOR_PUSH_SPEED

        options = ({"push_speed": CORRIDOR_PUSH_SPEED} if scene is not None else {}) | overrides["adaptive"]
        if parse_object_spec(obj).kind == "cylinder":
            options = {"push_direction": "line"} | options  # as the registry does
        pushing_controller = AdaptivePushing(AdaptiveConfig(limits=limits, **options))
        if planner is not None:
            follower = {"lookahead": FOLLOWER_LOOKAHEAD} | overrides["follower"]
            pushing_controller = CorridorFollower(pushing_controller, planner, **follower)
    else:
        heading = {"heading": "line"} if parse_object_spec(obj).kind == "cylinder" else {}
        pushing = PushingConfig(weights=weights, limits=limits, **(heading | overrides["pushing"]))
        pushing_controller = PushingMPPI(load_model("default", obj=obj), default_mppi_config(seed=seed,
                                         **overrides["mppi"]), pushing, planner=planner)
    result = run_episode(pushing_controller, goal, seed, scenario, protocol, name=controller)
    distance = np.hypot(result.object[:, 0] - goal[0], result.object[:, 1] - goal[1])
    near = int(np.nonzero(distance < result.accuracy + 0.03)[0][0])
    moving = np.nonzero(np.any(np.abs(result.commands) > 1e-9, axis=1))[0]
    creep = max(0.0, (moving[-1] - near) * 0.1) if len(moving) else 0.0
    return {"goal": goal, "seed": seed, "success": result.success, "accuracy": result.accuracy,
            "time": result.time, "creep": creep, "stop_reason": result.stop_reason}


def _run_case_item(item: tuple) -> dict:
    """:func:`run_case` on one numbered case ``(index, overrides, goal, seed, scene, controller, obj)``."""
    return run_case(*item[1:])


def run_cases(overrides: dict[str, dict], cases: list[tuple[tuple[float, float], int]], workers: int,
              scene: str | None = None, controller: str = "mppi", obj: str = "box") -> list[dict]:
    """:func:`run_case` on every ``(goal, seed)`` of ``cases`` in ``workers`` spawned processes, the records in
    case order. Ctrl-C (or SIGTERM after :func:`interrupt_on_sigterm`) stops the workers at once."""
    records: dict[int, dict] = {}
    items = [(i, overrides, goal, seed, scene, controller, obj) for i, (goal, seed) in enumerate(cases)]
    parallel_map(_run_case_item, items, workers, on_result=lambda item, record: records.__setitem__(item[0], record))
    return [records[i] for i in range(len(cases))]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--set", action="append", default=[], metavar="SECTION.NAME=VALUE")
    parser.add_argument("--goals", default="all", help="'all' or goals like '2,1;3,0'")
    parser.add_argument("--seeds", default="3000-3012", help="half-open range A-B")
    parser.add_argument("--scene", default=None, help="a shipped scene or scene file (its goals by default)")
    parser.add_argument("--controller", choices=("mppi", "adaptive"), default="mppi")
    parser.add_argument("--obj", default="box", help="object spec (the MPPI plans with its own shipped model)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--log", default="tune_pushing.jsonl")
    args = parser.parse_args()
    interrupt_on_sigterm()
    overrides = parse_overrides(args.set)
    default_goals = THESIS_GOALS
    if args.scene is not None:
        from mobipush.scenes import load_scene

        default_goals = [tuple(g) for g in load_scene(args.scene).goals]
    goals = default_goals if args.goals == "all" else [tuple(map(float, g.split(","))) for g in args.goals.split(";")]
    first, last = map(int, args.seeds.split("-"))
    cases = [(g, s) for g in goals for s in range(first, last)]
    start = time.perf_counter()
    records = run_cases(overrides, cases, args.workers, args.scene, args.controller, args.obj)
    summary = {"controller": args.controller, "obj": args.obj, "set": args.set, "scene": args.scene, "seeds": args.seeds,
               "wall_s": round(time.perf_counter() - start)}
    for r in records:
        print(f"  seed {r['seed']} goal {r['goal']}: {r['stop_reason']}, {r['accuracy']:.2f} m, {r['time']:.1f} s")
    print(f"{'goal':>12} {'success':>8} {'accuracy':>9} {'time':>6} {'creep':>6}")
    for goal in goals:
        rows = [r for r in records if tuple(r["goal"]) == tuple(goal)]
        stats = {k: float(np.mean([r[k] for r in rows])) for k in ("success", "accuracy", "time", "creep")}
        summary[str(goal)] = {k: round(v, 3) for k, v in stats.items()}
        print(f"{str(goal):>12} {stats['success']:8.2f} {stats['accuracy']:9.3f} {stats['time']:6.2f} {stats['creep']:6.2f}")
    summary["accuracy"] = round(float(np.mean([r["accuracy"] for r in records])), 3)
    print(f"{'all':>12} {np.mean([r['success'] for r in records]):8.2f} {summary['accuracy']:9.3f}")
    with open(args.log, "a") as log:
        log.write(json.dumps(summary) + "\n")


if __name__ == "__main__":
    try:
        main()
    except KeyboardInterrupt:  # Ctrl-C or SIGTERM: the workers are already stopped; nothing is logged
        raise SystemExit("tune_pushing: interrupted; no summary was logged") from None
