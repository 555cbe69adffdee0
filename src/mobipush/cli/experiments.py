"""Experiment commands: ``bench`` (suites, Tables 5.2-5.5), ``compare`` (two result folders, paired),
``tune-controller`` (settings on tuning seeds) and ``bench-mppi`` (the controller's speed)."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Annotated

import typer

from mobipush.cli.app import command
from mobipush.cli.common import (
    OBJECT_HELP,
    ROBOT_HELP,
    check_device,
    check_positive,
    emit_json,
    on_interrupt,
    parse_goal,
    progress_bar,
    report,
)
from mobipush.core.episode import DEFAULT_ARRIVAL_RADIUS
from mobipush.errors import BadInput


@command("bench", "experiments")
def bench(
    what: Annotated[str | None, typer.Argument(metavar="speed", help="speed: time the parts instead (world, "
                                                                       "planning, the controller's step, its "
                                                                       "latency over ROS 2) into --out FILE.json.",
                                               show_default=False)] = None,
    parts: Annotated[str | None, typer.Option(metavar="A,B", help="With speed: the parts timed, of world, "
                                                                  "planning, step, ros (default: all).")] = None,
    samples: Annotated[int, typer.Option(help="With speed: the MPPI's K for the step and over ROS.")] = 256,
    quick: Annotated[bool, typer.Option("--quick", help="With speed: 10 s of world, 3 repeats of planning, a "
                                                        "15 s push over ROS (a check, not a figure).")] = False,
    suite: Annotated[str, typer.Option(metavar="NAME|FILE", help="Built-in suite (free, objects, real-profile, "
                                                                 "clutter-turn, clutter-detour, clutter-gap, "
                                                                 "thesis-detour, thesis-lab), suite group "
                                                                 "(obstacles: Table 5.3), fault sweep (faults), "
                                                                 "ablation study (ablations) or a suite TOML "
                                                                 "file.")] = "free",
    controllers: Annotated[str | None, typer.Option(metavar="A,B", help="Controllers, e.g. mppi,adaptive "
                                                                            "(default: the suite's).")] = None,
    seeds: Annotated[int | None, typer.Option(help="Seeds per goal, object and controller (default: the "
                                                   "suite's).")] = None,
    goals: Annotated[str | None, typer.Option(metavar='"X,Y X,Y"', help="Goals [m] (default: the suite's); "
                                                                         "X,Y,YAW_DEG for a pose goal.")] = None,
    block: Annotated[str | None, typer.Option(metavar="development|evaluation", help="Seed block: development "
                                                                                     "(10000 on, the tables so "
                                                                                     "far) or evaluation (100000 "
                                                                                     "on, held out: the final "
                                                                                     "tables, from a clean tree "
                                                                                     "only). Default: the "
                                                                                     "suite's.")] = None,
    out: Annotated[Path | None, typer.Option(metavar="DIR", help="Output folder (default: results/SUITE, "
                                                                 "results/SUITE-ROBOT with --robot, "
                                                                 "results/evaluation/... with --block "
                                                                 "evaluation).")] = None,
    robot: Annotated[str | None, typer.Option("--robot", metavar="SPEC", help="The robot of every member suite: "
                                                                                "husky, husky-flat, jackal or "
                                                                                "robot:KEY=VALUE,... (default: the "
                                                                                "suite's).")] = None,
    arrival_radius: Annotated[float | None, typer.Option(metavar="M", help="The shared stop's arrival radius of "
                                                                           "every member suite [m] (default: the "
                                                                           "suite's, 0.09).")] = None,
    workers: Annotated[int | None, typer.Option(help="Worker processes (default: all cores).")] = None,
    batch: Annotated[int, typer.Option(help="Run up to this many MPPI episodes in lockstep, planned with one "
                                            "rollout (1: one by one).")] = 1,
    precision: Annotated[str, typer.Option(metavar="episode|batch", help="Batched rollout precision: 'episode' "
                                                                         "keeps every record equal to the unbatched "
                                                                         "one, 'batch' (bfloat16) is faster and "
                                                                         "marks its records.")] = "episode",
    backend: Annotated[str, typer.Option(metavar="local|ray", help="Worker processes here, or Ray workers.")] = "local",
    address: Annotated[str | None, typer.Option(metavar="ADDRESS", help="With --backend ray: an existing cluster "
                                                                        "(ray://HOST:10001 or auto; default: a "
                                                                        "local Ray instance for the run).")] = None,
    device: Annotated[str, typer.Option(metavar="cpu|cuda", help="The controllers' torch device.")] = "cpu",
    no_figures: Annotated[bool, typer.Option("--no-figures", help="Skip the trajectory and distribution "
                                                                  "figures.")] = False,
    as_json: Annotated[bool, typer.Option("--json", help="Print the summary as one JSON object.")] = False,
) -> None:
    """Run an experiment suite (resumable): episodes.csv, summary.md/json and figures; or, as ``bench speed``,
    time the world, the planning, the controller's step and its latency over ROS 2 in one record."""
    if what is not None:
        if what != "speed":
            raise BadInput(f"bench {what!r}: the only argument is 'speed' (suites are chosen with --suite)")
        from mobipush.speed import PARTS

        chosen = [p.strip() for p in parts.split(",") if p.strip()] if parts else list(PARTS)
        _bench_speed(chosen, samples, quick, out, as_json)
        return
    from mobipush.control.batched import PRECISIONS
    from mobipush.experiments.kinds import load_experiment
    from mobipush.experiments.robots import robot_folder
    from mobipush.experiments.runner import BACKENDS, check_output

    experiment = load_experiment(suite)
    if robot is not None:
        experiment = experiment.with_robot(robot)
    if arrival_radius is not None:
        experiment = experiment.with_arrival_radius(arrival_radius)
    experiment = experiment.with_overrides(
        seeds=seeds, goals=[parse_goal(g) for g in goals.split()] if goals else None,
        controllers=[c.strip() for c in controllers.split(",") if c.strip()] if controllers else None,
        first_seed=_block_first_seed(block))
    check_positive(workers=workers, batch=batch)
    if precision not in PRECISIONS:
        raise BadInput(f"--precision {precision!r}: choose one of {', '.join(PRECISIONS)}")
    if backend not in BACKENDS:
        raise BadInput(f"--backend {backend!r}: choose one of {', '.join(BACKENDS)}")
    if address is not None and backend != "ray":
        raise BadInput("--address needs --backend ray")
    if backend == "ray":
        import importlib.util

        if importlib.util.find_spec("ray") is None:
            raise BadInput("--backend ray needs Ray: pip install 'mobipush[ray]'")
    check_device(device)
    name = experiment.name if robot in (None, "husky") else f"{experiment.name}-{robot_folder(robot)}"
    if arrival_radius is not None:
        name = f"{name}-arrival-{arrival_radius:g}"
    out = out or Path("results") / ("evaluation" if block == "evaluation" else "") / name
    for member, folder in experiment.folders(out):
        check_output(member, folder)  # another suite's results there are refused before the progress bar
    with progress_bar(quiet=as_json) as bar:
        task = bar.add_task(f"suite {experiment.name}", total=None, info="")
        with on_interrupt(f"finished episodes are kept in {out}; rerun to continue"):
            experiment.run(out, workers=workers or os.cpu_count() or 1,
                           progress=lambda done, total, key: bar.update(task, completed=done, total=total, info=key),
                           batch=batch, precision=precision, backend=backend, address=address, device=device)
    summary = experiment.report(out, figures=not no_figures)
    if as_json:
        emit_json(summary)
        return
    typer.echo((out / "summary.md").read_text())
    typer.echo(f"results in {out}")


def _block_first_seed(block: str | None) -> int | None:
    """``--block``'s first seed (None: the suite's own). The evaluation block runs only from a clean tree: its
    records are the final tables, and their provenance must name a commit that holds the code."""
    if block is None:
        return None
    from mobipush.core.seeds import first_seed
    from mobipush.core.source import source_commit

    start = first_seed(block)
    if block == "evaluation":
        sha, dirty = source_commit()
        if sha is None or dirty:
            raise BadInput("--block evaluation: the held-out seeds run from a clean git checkout only (commit "
                           "first): their records are the final tables" + ("" if sha else "; no checkout found"))
    return start


def _bench_speed(parts: list[str], samples: int, quick: bool, out: Path | None, as_json: bool) -> None:
    """``bench speed``: :func:`mobipush.speed.bench_speed` into ``out`` (JSON), printed."""
    import sys

    import torch

    from mobipush.core.io import atomic_write_bytes
    from mobipush.speed import bench_speed

    if out is not None and out.suffix != ".json":
        raise BadInput(f"--out {out}: bench speed writes one JSON file (FILE.json)")
    durations = {"world_seconds": 10.0, "planning_repeats": 3, "ros_duration": 15.0} if quick else {}
    with progress_bar(quiet=as_json) as bar:
        task = bar.add_task("bench speed", total=None, info="")
        with on_interrupt("nothing was written"):
            record = bench_speed(parts, samples, threads=torch.get_num_threads(),
                                 progress=lambda part: bar.update(task, info=part), **durations)
    record = {"command": " ".join(["mobipush", *sys.argv[1:]]), **record}
    if out is not None:
        out.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_bytes(out, (json.dumps(record, indent=2) + "\n").encode())
    if as_json:
        emit_json(record)
        return
    for part in ("world", "planning", "step", "ros"):
        if part in record:
            typer.echo(f"{part}: {json.dumps(record[part])}")
    if out is not None:
        typer.echo(f"written to {out}")


@command("tables", "experiments")
def tables_command(
    check: Annotated[bool, typer.Option("--check", help="Only check: exit 1 naming every marked table that differs "
                                                        "from its records.")] = False,
    root: Annotated[Path, typer.Option(metavar="DIR", help="The checkout whose README.md, docs/ and results/ are "
                                                           "used.")] = Path("."),
) -> None:
    """Rewrite the result tables marked ``<!-- table:NAME -->`` in the README and docs/ from the committed records
    under results/ (``mobipush.experiments.tables``), or check that they match."""
    from mobipush.core.io import atomic_write_bytes
    from mobipush.experiments.tables import documents, render, stale_tables

    files = [f for f in documents(root) if f.is_file()]
    if not files:
        raise BadInput(f"--root {root}: no README.md or docs/ there")
    if check:
        stale = stale_tables(files, root / "results")
        for line in stale:
            typer.echo(f"stale: {line}")
        if stale:
            raise typer.Exit(1)
        typer.echo(f"every marked table in {len(files)} files matches its records")
        return
    for file in files:
        text = file.read_text()
        new = render(text, root / "results")
        if new != text:
            atomic_write_bytes(file, new.encode())
            typer.echo(f"rewrote {file}")


@command("compare", "experiments")
def compare_command(
    first: Annotated[Path, typer.Argument(metavar="FIRST", help="A suite's result folder (with episodes/).")],
    second: Annotated[Path, typer.Argument(metavar="SECOND", help="Another, compared against FIRST.")],
    controller: Annotated[str, typer.Option(metavar="NAME", help="Whose episodes to pair.")] = "mppi",
    obj: Annotated[str | None, typer.Option("--obj", metavar="SPEC", help="Only this object's episodes (default: "
                                                                         "all).")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print the comparison as one JSON object.")] = False,
) -> None:
    """Pair two result folders' episodes on (object, goal, seed): success rates, and SECOND minus FIRST in accuracy
    where both succeeded (paired bootstrap CI, Wilcoxon p)."""
    from mobipush.experiments.compare import compare_folders

    result = compare_folders(first, second, controller, obj)
    if as_json:
        emit_json(result)
        return
    low, high = result["accuracy_ci"]
    typer.echo(f"{result['episodes']} paired episodes: success {result['success'][0]:.3f} -> {result['success'][1]:.3f}; "
               f"accuracy where both succeeded ({result['pairs']} pairs): {result['accuracy_difference']:+.4f} m "
               f"[{low:+.4f}, {high:+.4f}], Wilcoxon p = {result['accuracy_p']:.2g}; commits {result['commits']}")


@command("tune-controller", "experiments")
def tune_controller_command(
    settings: Annotated[list[str] | None, typer.Option("--set", metavar="SECTION.NAME=VALUE",
                                                       help="Override one setting (repeatable); SECTION: weights, "
                                                            "critics (critics.angle.weight=10), pushing, mppi, "
                                                            "corridor, planner (mppi); adaptive, follower, planner "
                                                            "(adaptive). VALUE is JSON.")] = None,
    controller: Annotated[str, typer.Option(metavar="mppi|adaptive", help="The controller tuned.")] = "mppi",
    seeds: Annotated[str, typer.Option(metavar="A-B", help="Tuning seeds, the half-open range A-B (never the "
                                                            "development or evaluation blocks, 10000 "
                                                            "on).")] = "3000-3012",
    goals: Annotated[str | None, typer.Option(metavar='"X,Y X,Y"', help="Goals [m] (default: the six thesis goals, "
                                                                      "or the scene's).")] = None,
    scene: Annotated[str | None, typer.Option(metavar="NAME|FILE", help="Push between this scene's obstacles, with "
                                                                        "its protocol.")] = None,
    obj: Annotated[str, typer.Option("--obj", metavar="SPEC", help=OBJECT_HELP)] = "box",
    robot: Annotated[str, typer.Option("--robot", metavar="SPEC", help=ROBOT_HELP)] = "husky",
    model: Annotated[str, typer.Option(metavar="DIR|NAME|default", help="The MPPI's dynamics model: a checkpoint "
                                                                        "folder, a shipped model, or default (the "
                                                                        "robot's and object's own).")] = "default",
    limits: Annotated[str | None, typer.Option(metavar="sim|real", help="Limit profile (default: the scene's, "
                                                                        "else sim).")] = None,
    arrival_radius: Annotated[float, typer.Option(metavar="M", help="The shared stop's arrival radius "
                                                                    "[m].")] = DEFAULT_ARRIVAL_RADIUS,
    workers: Annotated[int, typer.Option(help="Worker processes.")] = 2,
    log: Annotated[Path | None, typer.Option(metavar="FILE", help="Append the run's summary as one JSON line.")] = None,
    figure: Annotated[Path | None, typer.Option(metavar="FILE.png", help="Draw every push, one panel each (its "
                                                                         "paths, stop, accuracy and time; a "
                                                                         "scene's costmap and corridor).")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print the summary as one JSON object.")] = False,
) -> None:
    """Try controller settings on tuning seeds: per goal success, accuracy, time and creep (the seconds pushed
    after the object first came within 3 cm of where it ended), how the pushes stopped, the overrides passed as a
    suite's controller options would be."""
    import time

    from mobipush.experiments.tuning import parse_overrides, run_tuning, stop_counts, summarize, tuning_suite

    first, dash, last = seeds.partition("-")
    if not (dash and first.strip().isdigit() and last.strip().isdigit()):
        raise BadInput(f"--seeds {seeds!r}: give a half-open range A-B, e.g. 3000-3012")
    if workers < 1:
        raise BadInput(f"--workers {workers} must be >= 1")
    if figure is not None and figure.suffix.lower() != ".png":
        raise BadInput(f"--figure {figure}: give a .png file")
    goal_list = [parse_goal(g) for g in goals.split()] if goals else None
    suite = tuning_suite(controller, parse_overrides(settings or []), range(int(first), int(last)), goal_list, scene,
                         obj, robot, limits, arrival_radius, model)
    start = time.perf_counter()
    with on_interrupt("nothing was logged"), progress_bar(quiet=as_json) as bar:
        task = bar.add_task("tuning", total=suite.seeds * len(suite.goals), info="")

        def seen(case) -> None:
            bar.update(task, advance=1, info=f"seed {case.seed} {case.goal}: {case.stop_reason}")

        records: list[dict] | None = [] if figure is not None else None
        results = run_tuning(suite, workers, seen, records)
    # logs from before the option have none, so the default is left out
    radius = {"arrival_radius": arrival_radius} if arrival_radius != DEFAULT_ARRIVAL_RADIUS else {}
    planned_with = {"model": model} if model != "default" else {}
    summary = {"controller": controller, "obj": obj, "robot": robot, "set": settings or [], "scene": scene,
               "seeds": seeds, **radius, **planned_with, "wall_s": round(time.perf_counter() - start), **summarize(results),
               "stops": stop_counts(results)}
    if figure is not None:
        from mobipush.viz.experiments import plot_pushes, scene_background

        plot_pushes(records, figure, scene_background(scene) if scene else None,
                    title=" ".join(settings or []) or "defaults")
    if log is not None or as_json:  # a record under results/ names the code that made it
        from mobipush.core.source import commit_record

        traced = {**summary, **commit_record()}
        if log is not None:
            with open(log, "a") as file:
                file.write(json.dumps(traced) + "\n")
        if as_json:
            emit_json(traced)
            return
    yaw = "yaw_error" in summary["all"]
    typer.echo(f"{'goal':>12} {'success':>8} {'accuracy':>9} {'time':>6} {'creep':>6}" + ("  yaw[deg]" if yaw else ""))
    for goal in [*dict.fromkeys(str(r.goal) for r in results), "all"]:
        row = summary[goal]
        typer.echo(f"{goal:>12} {row['success']:8.2f} {row['accuracy']:9.3f} {row['time']:6.2f} {row['creep']:6.2f}"
                   + (f" {row['yaw_error']:9.1f}" if yaw else ""))
    typer.echo("stops: " + ", ".join(f"{reason} {count}" for reason, count in summary["stops"].items()))
    if figure is not None:
        typer.echo(f"figure: {figure}")


@command("bench-mppi", "experiments")
def bench_mppi_command(
    samples: Annotated[int, typer.Option("--samples", "-K", help="Sampled trajectories K.")] = 1024,
    horizon: Annotated[int, typer.Option("--horizon", "-T", help="Horizon T (the deployed MPPI's under the "
                                                                 "simulated limits: 30).")] = 30,
    members: Annotated[int, typer.Option("--members", "-M", help="Ensemble members of --random-model.")] = 3,
    device: Annotated[str, typer.Option(metavar="cpu|cuda", help="Torch device.")] = "cpu",
    model: Annotated[Path | None, typer.Option(metavar="DIR", help="Checkpoint folder instead of the shipped "
                                                                   "model.")] = None,
    random_model: Annotated[bool, typer.Option("--random-model", help="Plan with a freshly initialised "
                                                                      "M x 4 x 128 ensemble instead.")] = False,
    matmul_dtype: Annotated[str, typer.Option(metavar="auto|float32|bfloat16", help="Matmul precision in our "
                                                                                    "rollout.")] = "auto",
    repeats: Annotated[int, typer.Option(help="Timed control steps (median reported).")] = 20,
    skip_pytorch_mppi: Annotated[bool, typer.Option("--skip-pytorch-mppi", help="Do not time the pytorch-mppi "
                                                                                "package.")] = False,
    scene: Annotated[str | None, typer.Option(metavar="NAME|FILE", help="Also time the step with this scene's "
                                                                        "corridor terms.")] = None,
    plain_loop: Annotated[bool, typer.Option("--plain-loop", help="Time the rollout's plain loop instead of the "
                                                                  "hand-fused one (the same values).")] = False,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
) -> None:
    """Time the pushing controller's control period (act), its engine step and each phase, against the bare
    forward passes of its model, pytorch-mppi and this CPU's matmul rate, all in one run (with ``--json``, also
    the commit timed and whether the tree was clean)."""

    from mobipush.control.bench import bench_mppi

    if samples < 1 or horizon < 1 or members < 1 or repeats < 1:
        raise BadInput("--samples, --horizon, --members and --repeats must be positive")
    check_device(device)
    if matmul_dtype not in ("auto", "float32", "bfloat16"):
        raise BadInput(f"--matmul-dtype {matmul_dtype!r} must be auto, float32 or bfloat16")
    if random_model and model is not None:
        raise BadInput("--model and --random-model exclude each other")
    ensemble = None
    if model is not None:
        from mobipush.models import load

        ensemble = load(model, device=device)
    corridor_cost = None
    if scene is not None:
        from mobipush.control.bench import BENCH_GOAL
        from mobipush.control.corridor_planner import CorridorPlanner
        from mobipush.planning import scene_costmap
        from mobipush.spec.scenes import load_scene

        scene_spec = load_scene(scene)
        goal = scene_spec.goals[0] if scene_spec.goals else BENCH_GOAL
        planner = CorridorPlanner(scene_costmap(scene_spec), device=device)
        corridor_cost, _ = planner.cost_for((0.0, 0.0), goal)
    result = bench_mppi(samples, horizon, members, device=device, model=ensemble, repeats=repeats,
                        with_pytorch_mppi=not skip_pytorch_mppi, matmul_dtype=matmul_dtype,
                        corridor_cost=corridor_cost, random_model=random_model, fused_loop=not plain_loop)
    if as_json:  # a record others can trace: the code it timed
        from mobipush.core.source import commit_record

        result.update(commit_record(short=False))
    report(result, as_json)
