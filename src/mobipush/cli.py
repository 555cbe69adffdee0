"""The ``mobipush`` command line. Each command is a thin adapter over the library."""

from __future__ import annotations

import json
import math
import sys
from contextlib import contextmanager
from pathlib import Path
from typing import Annotated

import typer

from mobipush.errors import BadInput, InputError

INTERRUPT_EXIT = 130
"""Exit status after Ctrl-C (128 + SIGINT), as shells report it."""


class Interrupted(Exception):
    """Ctrl-C stopped a command; the message says what was kept. (Typer turns a bare KeyboardInterrupt into a
    silent exit 130; this one reaches :func:`main`, which says so on stderr.)"""


@contextmanager
def _on_interrupt(kept: str):
    """Turn Ctrl-C inside the block into :class:`Interrupted` with what was ``kept``."""
    try:
        yield
    except KeyboardInterrupt:
        raise Interrupted(kept) from None

app = typer.Typer(
    add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
    help="Learning-based pushing with a mobile robot.",
)


@app.callback()
def _settings(
    threads: Annotated[int | None, typer.Option(
        help="CPU threads for torch (default 1, or $MOBIPUSH_THREADS; 0: all cores). One thread degrades "
             "gracefully when other processes share the cores.")] = None,
) -> None:
    """Learning-based pushing with a mobile robot."""
    from mobipush.control.threads import use_threads

    use_threads(threads)


def _fail(message: str) -> None:
    typer.echo(f"error: {message}", err=True)
    raise typer.Exit(code=2)


def _emit_json(obj: dict) -> None:
    typer.echo(json.dumps(obj, default=float))


def _report(obj: dict, as_json: bool) -> None:
    """One JSON object, or one aligned ``key: value`` line per entry."""
    if as_json:
        _emit_json(obj)
        return
    width = max((len(k) for k in obj), default=0)
    for key, value in obj.items():
        typer.echo(f"{key:>{width}}: {value}")


def _progress_bar(quiet: bool = False):
    """A rich progress bar; tasks carry an ``info`` field shown after the bar. ``quiet`` clears it at the end."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    columns = ("[progress.description]{task.description}", BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
               TextColumn("{task.fields[info]}"))
    return Progress(*columns, transient=quiet)


def _parse_xy(text: str, what: str = "goal") -> tuple[float, float]:
    try:
        x, y = (float(v) for v in text.split(","))
    except ValueError:
        raise BadInput(f"{what} {text!r} must look like X,Y") from None
    if not all(math.isfinite(v) for v in (x, y)):
        raise BadInput(f"{what} {text!r} must be finite")
    return x, y


@app.command()
def demo(
    out: Annotated[Path, typer.Option(help="Folder for the picture and metrics.")] = Path("mobipush-demo"),
    seed: Annotated[int, typer.Option(help="Seed of the initial conditions.")] = 0,
    samples: Annotated[int | None, typer.Option(help="MPPI samples K (default: the controller's).")] = None,
    scripted: Annotated[bool, typer.Option(help="Run the scripted straight push instead (no model).")] = False,
    scene: Annotated[str | None, typer.Option(help="Push to this scene's goals between its obstacles instead.")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print the metrics as one JSON object.")] = False,
) -> None:
    """The main job: push the thesis box to the six goals of Figure 4.6 with the shipped model."""
    if scripted:
        from mobipush.demo import run_scripted_demo

        result = run_scripted_demo(out)
        _report(result, as_json)
        return
    from mobipush.demo import run_demo

    if samples is not None and samples < 1:
        raise BadInput(f"--samples={samples} must be >= 1")
    results, table = run_demo(out, seed=seed, samples=samples, scene=scene,
                              progress=None if as_json else lambda r: typer.echo(
                                  f"goal ({r.goal[0]:g}, {r.goal[1]:g}): {r.stop_reason}, accuracy {r.accuracy:.3f} m, "
                                  f"{r.time:.1f} s"))
    if as_json:
        _emit_json({"episodes": [r.metrics() for r in results], "out": str(out)})
    else:
        typer.echo(table)
        typer.echo(f"picture: {out / 'demo.png'}")


@app.command()
def push(
    goal: Annotated[str, typer.Option(help="Goal X,Y of the object [m].")],
    controller: Annotated[str, typer.Option(help="mppi, adaptive (Krivic et al.), sac or a registered one.")] = "mppi",
    seed: Annotated[int, typer.Option(help="Seed of the Table 4.2 initial condition and the world.")] = 0,
    obj: Annotated[str, typer.Option("--obj", help="Object spec.")] = "box",
    model: Annotated[str, typer.Option(help="Checkpoint folder or 'default'.")] = "default",
    samples: Annotated[int | None, typer.Option(help="MPPI samples K.")] = None,
    policy: Annotated[str, typer.Option(help="SAC policy folder or 'default'.")] = "default",
    limits: Annotated[str, typer.Option(help="Limit profile: sim or real.")] = "sim",
    scene: Annotated[str | None, typer.Option(help="Push between the obstacles of a shipped scene or scene file.")] = None,
    plot: Annotated[Path | None, typer.Option(help="Draw the episode (Figure 5.3 style) here.")] = None,
    live: Annotated[bool, typer.Option(help="Stream the push to Foxglove (ws://127.0.0.1:PORT), in real time.")] = False,
    live_port: Annotated[int, typer.Option(help="Port of the live view's WebSocket server.")] = 8765,
    mcap: Annotated[Path | None, typer.Option(help="Record the live view's scene into this MCAP file.")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print the metrics as one JSON object.")] = False,
) -> None:
    """Run one pushing episode under the protocol of design.md section 2."""
    from mobipush.experiments import run_episode
    from mobipush.registry import ControllerRequest, default_registry
    from mobipush.world import Scenario

    xy = _parse_xy(goal)
    if seed < 0:
        raise BadInput(f"--seed={seed} must be >= 0")
    if samples is not None and samples < 1:
        raise BadInput(f"--samples={samples} must be >= 1")
    from mobipush.core import EpisodeProtocol

    protocol = costmap = corridor = None
    obstacles = ()
    if scene is not None:
        from mobipush.planning import plan_corridor, scene_costmap
        from mobipush.scenes import load_scene

        scene_spec = load_scene(scene)
        obstacles, protocol = scene_spec.obstacles, EpisodeProtocol(timeout=scene_spec.timeout)
        costmap = scene_costmap(scene_spec)
        corridor = plan_corridor(costmap, (0.0, 0.0), xy)  # refuses a goal it cannot reach before anything moves
    scenario = Scenario(obj=obj, limits=limits, obstacles=obstacles)
    registry = default_registry()
    if controller not in registry.names(pushing=True):
        raise BadInput(f"--controller {controller!r}: choose one of {', '.join(registry.names(pushing=True))}")
    request = ControllerRequest(limits=limits, obj=obj, seed=seed, model=model, samples=samples, policy=policy,
                                scene=scene)
    if not 1 <= live_port <= 65535:
        raise BadInput(f"--live-port={live_port} must be in 1..65535")
    if mcap is not None and not mcap.parent.is_dir():
        raise BadInput(f"--mcap {mcap}: folder {mcap.parent} does not exist")
    ctrl = registry.build(controller, request)
    view = observer = None
    if live or mcap is not None:
        from mobipush.live import LiveView

        view = LiveView(scenario.object_spec, scenario.robot, port=live_port if live else None,
                        mcap=str(mcap) if mcap else None)
        observer = _live_observer(view, ctrl, xy, corridor, real_time=live)
        if live:
            typer.echo(f"live view: open Foxglove and connect to ws://127.0.0.1:{view.port}", err=True)
    try:
        result = run_episode(ctrl, xy, seed, scenario, protocol, name=controller, observer=observer)
    finally:
        if view is not None:
            view.close()
    if plot is not None:
        from mobipush.experiments.plots import plot_episodes

        plot_episodes([result], scenario.object_spec, plot, title=f"{controller}, seed {seed}"
                      + (f", scene {scene}" if scene else ""), obstacles=obstacles, corridor=corridor, costmap=costmap)
    _report(result.metrics(), as_json)


def _live_observer(view, controller, goal, corridor, real_time: bool):
    """An episode observer that shows each state (with the controller's plan) and, live, keeps to real time."""
    import time

    start = time.monotonic()
    guide = corridor.guide if corridor is not None else None

    def observe(_state, _command, next_state) -> None:
        planned = getattr(controller, "planned_path", None)
        plan = planned() if planned is not None else None
        view.show(next_state, goal, plan=plan[:, 2:4] if plan is not None else None, guide=guide)
        if real_time:
            time.sleep(max(0.0, start + next_state.time - time.monotonic()))

    return observe


@app.command()
def plan(
    scene: Annotated[str, typer.Option(help="Shipped scene (clutter-turn, clutter-detour, clutter-gap, lab) or a "
                                            "scene TOML file.")],
    plot: Annotated[Path, typer.Option(help="Write Figure 4.2's five panels here (PNG).")],
    goal: Annotated[str | None, typer.Option(help="Goal X,Y of the object [m] (default: the scene's first).")] = None,
    from_scan: Annotated[bool, typer.Option("--from-scan", help="Map from the robot's LiDAR scan, not the scene.")] = False,
    seed: Annotated[int, typer.Option(help="Seed of the Table 4.2 start (robot pose of the scan).")] = 0,
    resolution: Annotated[float, typer.Option(help="Cell size [m].")] = 0.05,
    as_json: Annotated[bool, typer.Option("--json", help="Print the plan's figures as one JSON object.")] = False,
) -> None:
    """Plan a pushing corridor (section 4.1.3): costmap, Voronoi grid, A* path, corridor."""
    import time

    import numpy as np

    from mobipush.planning import Costmap, build_corridor, plan_path, scene_grid, voronoi_graph
    from mobipush.planning.plots import plot_planning
    from mobipush.scenes import load_scene

    scene_spec = load_scene(scene)
    if goal is not None:
        xy = _parse_xy(goal)
    elif scene_spec.goals:
        xy = scene_spec.goals[0]
    else:
        raise BadInput(f"--goal: scene {scene_spec.name!r} has no goals; give one")
    if not (0.005 <= resolution <= 0.5):
        raise BadInput(f"--resolution={resolution} must be in [0.005, 0.5] m")
    grid = scene_grid(scene_spec.bounds, resolution)
    scan_points = unknown = None
    started = time.perf_counter()
    if from_scan:
        from mobipush.experiments.episode import collision_free_start
        from mobipush.world import LidarConfig, Scenario, World

        world = World(Scenario(obstacles=scene_spec.obstacles, limits=scene_spec.limits, seed=seed))
        collision_free_start(world, xy, seed)
        state = world.state
        lidar = LidarConfig()
        angles, ranges = world.scan(lidar)
        started = time.perf_counter()
        costmap, unknown = Costmap.from_scan(grid, state.robot[0:3], angles, ranges, lidar.max_range)
        hit = np.isfinite(ranges)
        heading = state.robot[2] + angles[hit]
        scan_points = np.stack([state.robot[0] + ranges[hit] * np.cos(heading),
                                state.robot[1] + ranges[hit] * np.sin(heading)], axis=1)
    else:
        costmap = Costmap.from_rectangles(grid, scene_spec.obstacles)
    voronoi = voronoi_graph(costmap)
    path = plan_path(costmap, (0.0, 0.0), xy, voronoi)
    corridor = build_corridor(costmap, path)
    seconds = time.perf_counter() - started
    plot_planning(plot, costmap, voronoi, corridor, (0.0, 0.0), xy, scan_points, unknown,
                  title=f"{scene_spec.name}: corridor to ({xy[0]:g}, {xy[1]:g})" + (" from the LiDAR scan" if from_scan
                                                                                    else ""))
    length = float(np.hypot(*np.diff(path, axis=0).T).sum())
    _report({"scene": scene_spec.name, "goal": list(xy), "from_scan": from_scan, "cells": list(grid.shape),
             "path_length_m": round(length, 3), "min_corridor_radius_m": round(float(corridor.radii.min()), 3),
             "planning_ms": round(1e3 * seconds, 1), "plot": str(plot)}, as_json)


@app.command("world-info")
def world_info(obj: Annotated[str, typer.Option("--obj", help="Object spec.")] = "box") -> None:
    """Print the scene parameters for an object spec (checks the spec)."""
    from mobipush.world import Scenario, World

    world = World(Scenario(obj=obj))
    spec = world.spec
    _emit_json({"object": spec.name, "kind": spec.kind, "mass": spec.mass, "friction": spec.friction,
                "face_length": spec.face_length, "sim_dt": world.sim_dt, "control_dt": world.control_dt})


@app.command()
def collect(
    out: Annotated[Path, typer.Option(help="Dataset folder to write.")],
    episodes: Annotated[int, typer.Option(help="Episodes to collect (the thesis: 422).")] = 422,
    seed: Annotated[int, typer.Option(help="Seed; the same seed gives the same bytes.")] = 0,
    obj: Annotated[str, typer.Option("--obj", help="Object spec.")] = "box",
    policy: Annotated[str, typer.Option(help="navigation, random or controller:NAME.")] = "navigation",
    limits: Annotated[str, typer.Option(help="Limit profile: sim or real.")] = "sim",
    workers: Annotated[int, typer.Option(help="Worker processes (default: all cores).")] = 0,
    resume: Annotated[bool, typer.Option(help="Continue an interrupted collection in OUT.")] = False,
    as_json: Annotated[bool, typer.Option("--json", help="Print the counts as one JSON object.")] = False,
) -> None:
    """Collect pushing data (section 3.3.1) into a Parquet dataset."""
    from mobipush.collection import CollectionConfig
    from mobipush.collection import collect as run_collection

    config = CollectionConfig(episodes=episodes, seed=seed, obj=obj, policy=policy, limits=limits)  # validates
    if workers < 0:
        raise BadInput(f"--workers={workers} must be >= 0")
    with _progress_bar(quiet=as_json) as bar:
        task = bar.add_task("collecting", total=episodes, info="")
        with _on_interrupt(f"finished episodes are kept in {out}; rerun with --resume"):
            manifest = run_collection(config, out, workers=workers or None, resume=resume,
                                      progress=lambda done, total: bar.update(task, completed=done))
    summary = {"out": str(out), "episodes": manifest["episodes"], "samples": manifest["samples"],
               "complete": manifest["complete"]}
    if as_json:
        _emit_json(summary)
    else:
        typer.echo(f"{summary['episodes']} episodes, {summary['samples']} samples in {out}")


@app.command("inspect-data")
def inspect_data(
    data: Annotated[Path, typer.Argument(help="Dataset folder.")],
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
) -> None:
    """Validate a dataset (manifest, every shard) and print its counts and split sizes."""
    from mobipush.data import Dataset, contact_mask, spike_mask

    dataset = Dataset.open(data)
    arrays = dataset.arrays()
    keep = contact_mask(arrays["robot"], arrays["object"]) & spike_mask(arrays["robot"], arrays["object"])
    split = dataset.split()
    info = {"episodes": len(dataset.episodes), "rows": dataset.num_rows, "rows_in_contact": int(keep.sum()),
            "object": dataset.manifest["object"]["name"], "policy": dataset.manifest["policy"],
            "split_episodes": [len(split.train), len(split.validation), len(split.test)]}
    _report(info, as_json)




@app.command()
def train(
    data: Annotated[Path, typer.Option(help="Dataset folder.")],
    out: Annotated[Path, typer.Option(help="Checkpoint folder to write.")],
    arch: Annotated[str, typer.Option(help="pe-ensemble, pnn, det-mlp, det-ensemble, lstm or mdn.")] = "pe-ensemble",
    epochs: Annotated[int, typer.Option(help="Maximum epochs (early stopping on validation NLL).")] = 300,
    patience: Annotated[int, typer.Option(help="Epochs without improvement before stopping.")] = 30,
    members: Annotated[int, typer.Option(help="Ensemble members.")] = 3,
    layers: Annotated[int, typer.Option(help="Hidden layers.")] = 4,
    width: Annotated[int, typer.Option(help="Neurons per hidden layer.")] = 128,
    batch_size: Annotated[int, typer.Option(help="Batch size per member.")] = 64,
    lr: Annotated[float, typer.Option(help="Adam learning rate.")] = 5e-4,
    activation: Annotated[str, typer.Option(help="relu, tanh, sigmoid or silu.")] = "relu",
    seed: Annotated[int, typer.Option(help="Seed of initialisation and batches.")] = 0,
    split_seed: Annotated[int, typer.Option(help="Seed of the 70/10/20 episode split.")] = 0,
    as_json: Annotated[bool, typer.Option("--json", help="Print the test metrics as one JSON object.")] = False,
) -> None:
    """Train a dynamics model (section 3.2) and save it with its test metrics."""
    from mobipush.models import zoo
    from mobipush.models.ensemble import EnsembleConfig
    from mobipush.models.training import TrainConfig
    from mobipush.models.workflow import train_model

    if arch not in zoo.ARCHITECTURES or arch == "analytical":
        raise BadInput(f"--arch {arch!r}: choose one of {', '.join(a for a in zoo.ARCHITECTURES if a != 'analytical')}")
    ens = EnsembleConfig(members=members, layers=layers, width=width, activation=activation)
    tc = TrainConfig(epochs=epochs, patience=patience, batch_size=batch_size, lr=lr, seed=seed)
    with _progress_bar(quiet=as_json) as bar:
        task = bar.add_task(f"training {arch}", total=epochs, info="")
        model, result, metrics = train_model(
            data, out, arch, ens, tc, split_seed,
            progress=lambda e, v: bar.update(task, completed=e, info=f"best val NLL {v:.3f}"))
    if result is not None and result.interrupted:
        raise Interrupted(f"the best weights so far (epoch {max(result.best_epoch)}) are saved in {out}")
    summary = {"out": str(out), "epochs": result.epochs, "interrupted": result.interrupted,
               "best_validation": result.best_validation, "train_seconds": round(result.seconds, 1),
               "position_error_mm_at_horizon": metrics.position_error_mm[-1],
               "angle_error_deg_at_horizon": metrics.angle_error_deg[-1], "nll": metrics.nll,
               "coverage": metrics.coverage}
    _report(summary, as_json)


@app.command("evaluate-model")
def evaluate_model_command(
    data: Annotated[Path, typer.Option(help="Dataset folder (its test split is used).")],
    model: Annotated[str, typer.Option(help="Checkpoint folder or 'default'.")] = "default",
    horizon: Annotated[int, typer.Option(help="Open-loop prediction steps.")] = 20,
    plot: Annotated[Path | None, typer.Option(help="Write the error figure (Figure 5.1) here.")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
) -> None:
    """Open-loop accuracy, NLL, calibration and speed of a dynamics model on held-out episodes."""
    from mobipush.models.workflow import evaluate_model, load_model

    if horizon < 1:
        raise BadInput(f"--horizon={horizon} must be >= 1")
    loaded = load_model(model)
    result = evaluate_model(loaded, data, horizon)
    if plot is not None:
        from mobipush.models.plots import plot_errors

        plot_errors([result], plot, title=f"{horizon}-step open-loop error on the test episodes")
    if as_json:
        _emit_json(result.to_dict())
    else:
        typer.echo(f"windows: {result.windows}")
        typer.echo(f"position error at step {horizon}: {result.position_error_mm[-1]:.2f} mm")
        typer.echo(f"angle error at step {horizon}: {result.angle_error_deg[-1]:.3f} deg")
        typer.echo(f"NLL: {result.nll}  95% coverage: {result.coverage}")
        typer.echo(f"inference: {result.inference_ms_per_batch} ms per batch of {result.inference_batch}")


@app.command("compare-models")
def compare_models_command(
    data: Annotated[Path, typer.Option(help="Dataset folder.")],
    out: Annotated[Path, typer.Option(help="Folder for models, table and figure; reruns skip finished ones.")],
    archs: Annotated[str, typer.Option(help="Comma-separated architectures.")] = ",".join(
        ["pe-ensemble", "pnn", "det-mlp", "det-ensemble", "lstm", "mdn", "analytical"]),
    epochs: Annotated[int, typer.Option(help="Maximum epochs per network.")] = 300,
    patience: Annotated[int, typer.Option(help="Early-stopping patience.")] = 30,
    horizon: Annotated[int, typer.Option(help="Open-loop prediction steps.")] = 20,
    as_json: Annotated[bool, typer.Option("--json", help="Print the results as one JSON object.")] = False,
) -> None:
    """Appendix A: train and evaluate every architecture; writes comparison.md and comparison.png."""
    from mobipush.core.io import atomic_write_bytes
    from mobipush.models import zoo
    from mobipush.models.plots import plot_errors
    from mobipush.models.training import TrainConfig
    from mobipush.models.workflow import compare_models, comparison_table

    names = [a.strip() for a in archs.split(",") if a.strip()]
    unknown = [a for a in names if a not in zoo.ARCHITECTURES]
    if unknown or not names:
        raise BadInput(f"--archs: unknown {unknown}; choose from {', '.join(zoo.ARCHITECTURES)}")
    with _progress_bar(quiet=as_json) as bar:
        task = bar.add_task("comparing", total=epochs, info="")
        with _on_interrupt(f"finished architectures are kept in {out}; rerun to train the rest"):
            results = compare_models(data, out, names, TrainConfig(epochs=epochs, patience=patience), horizon,
                                     progress=lambda n, e, v: bar.update(task, completed=e, description=n,
                                                                         info=f"val {v:.3f}"))
    table = comparison_table(results)
    atomic_write_bytes(out / "comparison.md", table.encode())
    plot_errors(results, out / "comparison.png", title="Appendix A: open-loop error by architecture")
    if as_json:
        _emit_json({"results": [r.to_dict() for r in results]})
    else:
        typer.echo(table)


@app.command()
def tune(
    data: Annotated[Path, typer.Option(help="Dataset folder.")],
    out: Annotated[Path, typer.Option(help="Folder for the trial log; reruns continue it.")],
    strategy: Annotated[str, typer.Option(help="sequential (the thesis) or optuna.")] = "sequential",
    trials: Annotated[int, typer.Option(help="Optuna trials.")] = 20,
    epochs: Annotated[int, typer.Option(help="Maximum epochs per trial.")] = 100,
    patience: Annotated[int, typer.Option(help="Early-stopping patience.")] = 15,
    as_json: Annotated[bool, typer.Option("--json", help="Print the best settings as one JSON object.")] = False,
) -> None:
    """Hyperparameter search over Table 3.2 (section 3.4), resumable."""
    from mobipush.models.training import TrainConfig
    from mobipush.models.workflow import optuna_search, sequential_search

    tc = TrainConfig(epochs=epochs, patience=patience)

    def report(name, value, score):
        if not as_json:
            typer.echo(f"{name}={value}: validation NLL {score:.4f}")

    if strategy not in ("sequential", "optuna"):
        raise BadInput(f"--strategy {strategy!r} must be sequential or optuna")
    with _on_interrupt(f"finished trials are kept in {out}; rerun to continue"):
        if strategy == "sequential":
            summary = sequential_search(data, out, tc, progress=report)
        else:
            summary = optuna_search(data, out, trials, tc, progress=report)
    if as_json:
        _emit_json(summary)
    else:
        typer.echo(f"best: {summary['best']} (validation NLL {summary['validation_nll']:.4f})")


@app.command("train-sac")
def train_sac_command(
    out: Annotated[Path, typer.Option(help="Training folder: policy.zip (best), policy.json, checkpoint/.")],
    timesteps: Annotated[int, typer.Option(help="Total environment steps (the thesis: 1,000,000).")] = 1_000_000,
    seed: Annotated[int, typer.Option(help="Seed of SB3 and the environments.")] = 0,
    obj: Annotated[str, typer.Option("--obj", help="Object spec of the training world.")] = "box",
    limits: Annotated[str, typer.Option(help="Limit profile: sim or real.")] = "sim",
    eval_freq: Annotated[int, typer.Option(help="Evaluate every this many steps.")] = 10_000,
    eval_episodes: Annotated[int, typer.Option(help="Episodes per evaluation.")] = 12,
    checkpoint_freq: Annotated[int, typer.Option(help="Save a resumable checkpoint every this many steps.")] = 20_000,
    resume: Annotated[bool, typer.Option(help="Continue from OUT/checkpoint if present.")] = True,
    device: Annotated[str, typer.Option(help="Torch device.")] = "cpu",
    as_json: Annotated[bool, typer.Option("--json", help="Print a summary as one JSON object.")] = False,
) -> None:
    """Train the SAC baseline on mobipush/Push-v0 (section 4.2.2); Ctrl-C saves a checkpoint to resume from."""
    from mobipush.envs.sac_training import SACTrainConfig, train_sac

    config = SACTrainConfig(timesteps=timesteps, seed=seed, obj=obj, limits=limits, eval_freq=eval_freq,
                            eval_episodes=eval_episodes, checkpoint_freq=checkpoint_freq, device=device)
    with _progress_bar(quiet=as_json) as bar:
        task = bar.add_task("training SAC", total=timesteps, info="")
        result = train_sac(config, out, resume=resume, progress=lambda done, total, best: bar.update(
            task, completed=done, info=f"best eval reward {best:.1f}"))
    summary = {"out": str(out), "timesteps": result.timesteps, "train_seconds": round(result.seconds, 1),
               "best_mean_reward": result.best_mean_reward, "best_success_rate": result.best_success_rate,
               "interrupted": result.interrupted}
    _report(summary, as_json)
    if result.interrupted:
        raise Interrupted(f"the checkpoint in {out} resumes on the next run")


@app.command()
def bench(
    suite: Annotated[str, typer.Option(help="Built-in suite (free, objects, real-profile, clutter-turn, clutter-detour), "
                                            "suite group (obstacles: Table 5.3) or a suite TOML file.")] = "free",
    controllers: Annotated[str | None, typer.Option(help="Comma-separated controllers, e.g. mppi,adaptive.")] = None,
    seeds: Annotated[int | None, typer.Option(help="Seeds per goal, object and controller.")] = None,
    goals: Annotated[str | None, typer.Option(help='Goals, e.g. "3,0 2,1".')] = None,
    out: Annotated[Path | None, typer.Option(help="Output folder (default results/SUITE).")] = None,
    workers: Annotated[int | None, typer.Option(help="Worker processes (default: all cores).")] = None,
    figures: Annotated[bool, typer.Option(help="Draw the trajectory and distribution figures.")] = True,
    as_json: Annotated[bool, typer.Option("--json", help="Print the summary as one JSON object.")] = False,
) -> None:
    """Run an experiment suite (resumable) and write episodes.csv, summary.md/json and figures."""
    import os

    from mobipush.experiments import BUILTIN_GROUPS, load_suite, report_group, report_suite, run_group, run_suite

    grouped = suite in BUILTIN_GROUPS
    config = (BUILTIN_GROUPS[suite] if grouped else load_suite(suite)).with_overrides(
        seeds=seeds, goals=[_parse_xy(g) for g in goals.split()] if goals else None,
        controllers=[c.strip() for c in controllers.split(",") if c.strip()] if controllers else None)
    if workers is not None and workers < 1:
        raise BadInput(f"--workers={workers} must be >= 1")
    out = out or Path("results") / config.name
    run, report = (run_group, report_group) if grouped else (run_suite, report_suite)
    with _progress_bar(quiet=as_json) as bar:
        task = bar.add_task(f"suite {config.name}", total=None, info="")
        with _on_interrupt(f"finished episodes are kept in {out}; rerun to continue"):
            run(config, out, workers=workers or os.cpu_count() or 1,
                progress=lambda done, total, key: bar.update(task, completed=done, total=total, info=key))
    summary = report(config, out, figures=figures)
    if as_json:
        _emit_json(summary)
        return
    typer.echo((out / "summary.md").read_text())
    typer.echo(f"results in {out}")


@app.command("bench-mppi")
def bench_mppi_command(
    samples: Annotated[int, typer.Option("--samples", "-K", help="Sampled trajectories K.")] = 1024,
    horizon: Annotated[int, typer.Option("--horizon", "-T", help="Horizon T.")] = 20,
    members: Annotated[int, typer.Option("--members", "-M", help="Ensemble members (random model).")] = 3,
    device: Annotated[str, typer.Option(help="cpu or cuda.")] = "cpu",
    model: Annotated[Path | None, typer.Option(help="Checkpoint folder instead of a random ensemble.")] = None,
    matmul_dtype: Annotated[str, typer.Option(help="auto, float32 or bfloat16 matmuls in our rollout.")] = "auto",
    repeats: Annotated[int, typer.Option(help="Timed control steps (median reported).")] = 20,
    skip_pytorch_mppi: Annotated[bool, typer.Option(help="Do not time the pytorch-mppi package.")] = False,
    scene: Annotated[str | None, typer.Option(help="Also time the step with this scene's corridor terms.")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
) -> None:
    """Time one MPPI control step against the bare forward passes and pytorch-mppi (and the corridor cost)."""
    import torch

    from mobipush.control.bench import bench_mppi

    if samples < 1 or horizon < 1 or members < 1 or repeats < 1:
        raise BadInput("--samples, --horizon, --members and --repeats must be positive")
    if device.startswith("cuda") and not torch.cuda.is_available():
        raise BadInput(f"--device {device}: CUDA is not available on this machine")
    if matmul_dtype not in ("auto", "float32", "bfloat16"):
        raise BadInput(f"--matmul-dtype {matmul_dtype!r} must be auto, float32 or bfloat16")
    ensemble = None
    if model is not None:
        from mobipush.models import load

        ensemble = load(model, device=device)
    corridor_cost = None
    if scene is not None:
        from mobipush.control.bench import BENCH_GOAL
        from mobipush.control.corridor_planner import CorridorPlanner
        from mobipush.planning import scene_costmap
        from mobipush.scenes import load_scene

        scene_spec = load_scene(scene)
        goal = scene_spec.goals[0] if scene_spec.goals else BENCH_GOAL
        planner = CorridorPlanner(scene_costmap(scene_spec), device=device)
        corridor_cost, _ = planner.cost_for((0.0, 0.0), goal)
    result = bench_mppi(samples, horizon, members, device=device, model=ensemble, repeats=repeats,
                        with_pytorch_mppi=not skip_pytorch_mppi, matmul_dtype=matmul_dtype,
                        corridor_cost=corridor_cost)
    _report(result, as_json)


@app.command("ros-sim")
def ros_sim(
    goal: Annotated[str, typer.Option(help="Goal X,Y of the object [m].")],
    seed: Annotated[int, typer.Option(help="Seed of the Table 4.2 start, the world and the controller.")] = 0,
    controller: Annotated[str, typer.Option(help="A registered pushing controller (mppi, adaptive, sac, ...).")] = "mppi",
    scene: Annotated[str | None, typer.Option(help="Push between the obstacles of a shipped scene or scene file.")] = None,
    obj: Annotated[str, typer.Option("--obj", help="Object spec.")] = "box",
    samples: Annotated[int, typer.Option(help="MPPI samples K.")] = 256,
    model: Annotated[str, typer.Option(help="Checkpoint folder or 'default'.")] = "default",
    profile: Annotated[str, typer.Option(help="Parameter profile: sim (0.5 m/s) or real (0.3 m/s).")] = "sim",
    out: Annotated[Path, typer.Option(help="The data saver's dataset folder (appended to).")] = Path("mobipush-ros-sim"),
    rate: Annotated[float, typer.Option(help="Simulated seconds per wall-clock second.")] = 1.0,
    timeout: Annotated[float | None, typer.Option(help="The episode's timeout [s] (default 30, 90 with a scene).")] = None,
    corridor_from: Annotated[str, typer.Option(help="With --scene: 'scan' maps the obstacles from the LiDAR in the "
                                                    "corridor_planner node; '' plans on the scene's map.")] = "",
    pin_cpus: Annotated[bool, typer.Option(help="The controller node on CPU 0 alone, the lab's nodes on the "
                                                "others (taskset).")] = False,
    as_json: Annotated[bool, typer.Option("--json", help="Print the metrics as one JSON object.")] = False,
) -> None:
    """Push once over ROS on the simulated lab: roscore on a free port, the nodes of Figure 4.8 with sim_bridge in
    place of the robot, the result read back from the data saver's dataset; everything started is stopped."""
    xy = _parse_xy(goal)
    if seed < 0:
        raise BadInput(f"--seed={seed} must be >= 0")
    if samples < 1:
        raise BadInput(f"--samples={samples} must be >= 1")
    if timeout is not None and not (math.isfinite(timeout) and 1.0 <= timeout <= 3600.0):
        raise BadInput(f"--timeout={timeout} must be in [1, 3600] s")
    if profile not in ("sim", "real"):
        raise BadInput(f"--profile {profile!r}: choose sim or real")
    if not (math.isfinite(rate) and 0.05 <= rate <= 20):
        raise BadInput(f"--rate={rate} must be in [0.05, 20]")
    from mobipush.registry import default_registry

    registry = default_registry()
    if controller not in registry.names(pushing=True):
        raise BadInput(f"--controller {controller!r}: choose one of {', '.join(registry.names(pushing=True))}")
    if scene is not None:
        from mobipush.planning import plan_corridor, scene_costmap
        from mobipush.scenes import load_scene

        plan_corridor(scene_costmap(load_scene(scene)), (0.0, 0.0), xy)  # an unreachable goal is refused here
    from mobipush.objects import parse_object_spec

    parse_object_spec(obj)
    from mobipush.ros.sim_push import run_ros_sim

    with _on_interrupt(f"the episodes saved so far in {out}; every ROS process was stopped"):
        run = run_ros_sim(xy, out, seed=seed, controller=controller, scene=scene, obj=obj, samples=samples,
                          profile=profile, model=model, rate=rate, timeout=timeout, corridor_from=corridor_from,
                          pin_cpus=pin_cpus)
    report = run.result.metrics() | {"episode": run.episode, "dataset": str(run.out)}
    report["controller_latency"] = run.latency_summary()
    _report(report, as_json)


@app.command("import-bag")
def import_bag(
    bags: Annotated[list[Path], typer.Argument(help="ROS 1 .bag files or ROS 2 bag folders (sqlite3 or MCAP), "
                                                    "one episode each.")],
    out: Annotated[Path, typer.Option(help="Dataset folder (created, or appended to).")],
    obj: Annotated[str, typer.Option("--obj", help="Object spec of the pushed object.")] = "box",
    limits: Annotated[str, typer.Option(help="Limit profile the robot ran under: real or sim.")] = "real",
    robot_topic: Annotated[str, typer.Option(help="Robot pose topic (PoseStamped).")] = "/mocap_node/robot/pose",
    object_topic: Annotated[str, typer.Option(help="Object pose topic.")] = "/mocap_node/object/pose",
    cmd_topic: Annotated[str, typer.Option(help="Command topic (geometry_msgs/Twist).")] = "/cmd_vel",
    position_std: Annotated[float, typer.Option(help="Mocap position noise for the UKF [m].")] = 0.002,
    angle_std: Annotated[float, typer.Option(help="Mocap angle noise for the UKF [rad].")] = 0.005,
    as_json: Annotated[bool, typer.Option("--json", help="Print the summary as one JSON object.")] = False,
) -> None:
    """Turn recorded bags of mocap poses and commands into the dataset format (section 3.3 preprocessing), ready
    for `mobipush train`. Needs no ROS install (the rosbags library)."""
    from mobipush.ros.bags import BagTopics, ImportConfig, import_bags

    config = ImportConfig(topics=BagTopics(robot_topic, object_topic, cmd_topic), obj=obj, limits=limits,
                          position_std=position_std, angle_std=angle_std)
    manifest = import_bags(bags, out, config)
    _report({"dataset": str(out), "episodes": manifest["episodes"], "samples": manifest["samples"],
             "imported": len(bags), "rows_passing_filters": manifest["rows_passing_filters"]}, as_json)


def main() -> None:
    """Entry point with the project's exit codes: 2 for bad input, 1 for internal failures, 130 after Ctrl-C."""
    try:
        app()  # standalone mode: usage errors already exit with 2
    except InputError as err:
        typer.echo(f"error: {err}", err=True)
        sys.exit(2)
    except Interrupted as stop:
        typer.echo(f"interrupted: {stop}", err=True)
        sys.exit(INTERRUPT_EXIT)
    except KeyboardInterrupt:  # outside any command's own handling
        typer.echo("interrupted", err=True)
        sys.exit(INTERRUPT_EXIT)


if __name__ == "__main__":
    main()
