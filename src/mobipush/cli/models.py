"""Model and policy commands: ``train``, ``evaluate-model``, ``compare-models``, ``tune``, ``learn``,
``train-sac``, ``sac-curve``."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from mobipush.cli.app import command
from mobipush.cli.common import (
    OBJECT_HELP,
    ROBOT_HELP,
    Interrupted,
    check_folder_of,
    check_positive,
    emit_json,
    on_interrupt,
    progress_bar,
    report,
)
from mobipush.cli.readable import summary_lines
from mobipush.errors import BadInput

ALL_ARCHITECTURES = "pe-ensemble,pnn,det-mlp,det-ensemble,lstm,mdn,analytical"


def _open_dataset(data: Path):
    """The dataset, opened (and so validated) before any progress output or file appears."""
    from mobipush.data import Dataset

    return Dataset.open(data)


@command("train", "models")
def train(
    data: Annotated[list[Path], typer.Option(metavar="DIR", help="Dataset folder (with --context: repeatable, or a "
                                                                 "family folder).")],
    out: Annotated[Path, typer.Option(metavar="DIR", help="Checkpoint folder to write.")],
    arch: Annotated[str, typer.Option(metavar="NAME", help="pe-ensemble, pnn, det-mlp, det-ensemble, lstm or "
                                                           "mdn.")] = "pe-ensemble",
    epochs: Annotated[int, typer.Option(help="Maximum epochs (early stopping on validation NLL).")] = 300,
    patience: Annotated[int, typer.Option(help="Epochs without improvement before stopping.")] = 30,
    members: Annotated[int, typer.Option(help="Ensemble members.")] = 3,
    layers: Annotated[int, typer.Option(help="Hidden layers.")] = 4,
    width: Annotated[int, typer.Option(help="Neurons per hidden layer.")] = 128,
    batch_size: Annotated[int, typer.Option(help="Batch size per member.")] = 64,
    lr: Annotated[float, typer.Option(help="Adam learning rate.")] = 5e-4,
    activation: Annotated[str, typer.Option(metavar="NAME", help="relu, tanh, sigmoid or silu.")] = "relu",
    seed: Annotated[int, typer.Option(help="Seed of initialisation and batches.")] = 0,
    split_seed: Annotated[int, typer.Option(help="Seed of the 70/10/20 episode split.")] = 0,
    context: Annotated[bool, typer.Option("--context", help="One model for every object of the data, the object's "
                                                            "parameters as extra inputs.")] = False,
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
    if context:
        _train_contextual(data, out, arch, ens, tc, split_seed, as_json)
        return
    if len(data) != 1:
        raise BadInput(f"--data was given {len(data)} times; several datasets make one model only with --context")
    data = data[0]
    _open_dataset(data)
    with progress_bar(quiet=as_json) as bar:
        task = bar.add_task(f"training {arch}", total=epochs, info="")
        model, result, metrics = train_model(
            data, out, arch, ens, tc, split_seed,
            progress=lambda e, v: bar.update(task, completed=e, info=f"best validation NLL {v:.3f}"))
    if result is not None and result.interrupted:
        raise Interrupted(f"the best weights so far (epoch {max(result.best_epoch)}) are saved in {out}")
    report({"out": str(out), "epochs": result.epochs, "interrupted": result.interrupted,
            "best_validation": result.best_validation, "train_seconds": round(result.seconds, 1),
            "position_error_mm_at_horizon": metrics.position_error_mm[-1],
            "angle_error_deg_at_horizon": metrics.angle_error_deg[-1], "nll": metrics.nll,
            "coverage": metrics.coverage}, as_json)


def _train_contextual(data: list[Path], out: Path, arch: str, ens, tc, split_seed: int, as_json: bool) -> None:
    import numpy as np

    from mobipush.data.family import family_datasets
    from mobipush.models.workflow import train_contextual_model

    if arch != "pe-ensemble":
        raise BadInput(f"--context trains a probabilistic ensemble; --arch {arch!r} does not apply")
    for folder in (d for directory in data for d in family_datasets(directory)):
        _open_dataset(folder)
    with progress_bar(quiet=as_json) as bar:
        task = bar.add_task("training a contextual ensemble", total=tc.epochs, info="")
        _, result, metrics = train_contextual_model(
            data, out, ens, tc, split_seed,
            progress=lambda e, v: bar.update(task, completed=e, info=f"best validation NLL {v:.3f}"))
    if result.interrupted:
        raise Interrupted(f"the best weights so far (epoch {max(result.best_epoch)}) are saved in {out}")
    errors = [m.position_error_mm[-1] for m in metrics.values()]
    report({"out": str(out), "datasets": len(metrics), "epochs": result.epochs,
            "train_seconds": round(result.seconds, 1),
            "position_error_mm_at_horizon": float(np.mean(errors)) if errors else None}, as_json)


@command("evaluate-model", "models")
def evaluate_model_command(
    data: Annotated[Path, typer.Option(metavar="DIR", help="Dataset folder (its test split is used).")],
    model: Annotated[str, typer.Option(metavar="DIR|NAME|default", help="Checkpoint folder or shipped model.")] = "default",
    horizon: Annotated[int, typer.Option(help="Open-loop prediction steps.")] = 20,
    plot: Annotated[Path | None, typer.Option(metavar="FILE.png", help="Write the error figure (Figure 5.1).")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
) -> None:
    """Open-loop accuracy, NLL, calibration and speed of a dynamics model on held-out episodes."""
    from mobipush.models.resolve import load_model
    from mobipush.models.workflow import evaluate_model

    check_positive(horizon=horizon)
    check_folder_of("--plot", plot)
    _open_dataset(data)
    loaded = load_model(model)
    result = evaluate_model(loaded, data, horizon)
    if plot is not None:
        from mobipush.viz.models import plot_errors

        plot_errors([result], plot, title=f"{horizon}-step open-loop error on the test episodes")
    if as_json:
        emit_json(result.to_dict())
        return
    for line in summary_lines({
        "windows": result.windows, "position_error_mm_at_horizon": result.position_error_mm[-1],
        "angle_error_deg_at_horizon": result.angle_error_deg[-1], "nll": result.nll, "coverage": result.coverage,
        "inference_ms_per_batch": result.inference_ms_per_batch, "inference_batch": result.inference_batch,
    }):
        typer.echo(line)


@command("compare-models", "models")
def compare_models_command(
    data: Annotated[Path, typer.Option(metavar="DIR", help="Dataset folder.")],
    out: Annotated[Path, typer.Option(metavar="DIR", help="Folder for models, table and figure; reruns skip "
                                                          "finished ones.")],
    archs: Annotated[str, typer.Option(metavar="A,B", help="Comma-separated architectures (default: all "
                                                               "seven).")] = ALL_ARCHITECTURES,
    epochs: Annotated[int, typer.Option(help="Maximum epochs per network.")] = 300,
    patience: Annotated[int, typer.Option(help="Early-stopping patience.")] = 30,
    horizon: Annotated[int, typer.Option(help="Open-loop prediction steps.")] = 20,
    as_json: Annotated[bool, typer.Option("--json", help="Print the results as one JSON object.")] = False,
) -> None:
    """Appendix A: train and evaluate every architecture; writes comparison.md and comparison.png."""
    from mobipush.core.io import atomic_write_bytes
    from mobipush.models import zoo
    from mobipush.models.training import TrainConfig
    from mobipush.models.workflow import compare_models, comparison_table
    from mobipush.viz.models import plot_errors

    names = [a.strip() for a in archs.split(",") if a.strip()]
    unknown = [a for a in names if a not in zoo.ARCHITECTURES]
    if unknown or not names:
        raise BadInput(f"--archs: unknown {unknown}; choose from {', '.join(zoo.ARCHITECTURES)}")
    check_positive(horizon=horizon)
    train_config = TrainConfig(epochs=epochs, patience=patience)
    _open_dataset(data)
    with progress_bar(quiet=as_json) as bar:
        task = bar.add_task("comparing", total=epochs, info="")
        with on_interrupt(f"finished architectures are kept in {out}; rerun to train the rest"):
            results = compare_models(data, out, names, train_config, horizon,
                                     progress=lambda n, e, v: bar.update(task, completed=e, description=n,
                                                                         info=f"validation NLL {v:.3f}"))
    table = comparison_table(results)
    atomic_write_bytes(out / "comparison.md", table.encode())
    plot_errors(results, out / "comparison.png", title="Appendix A: open-loop error by architecture")
    if as_json:
        emit_json({"results": [r.to_dict() for r in results]})
    else:
        typer.echo(table)


@command("tune", "models")
def tune(
    data: Annotated[Path, typer.Option(metavar="DIR", help="Dataset folder.")],
    out: Annotated[Path, typer.Option(metavar="DIR", help="Folder for the trial log; reruns continue it.")],
    strategy: Annotated[str, typer.Option(metavar="NAME", help="sequential (the thesis) or optuna.")] = "sequential",
    trials: Annotated[int, typer.Option(help="Optuna trials.")] = 20,
    epochs: Annotated[int, typer.Option(help="Maximum epochs per trial.")] = 100,
    patience: Annotated[int, typer.Option(help="Early-stopping patience.")] = 15,
    workers: Annotated[int, typer.Option(help="Trials trained at once (processes here, or Ray tasks).")] = 1,
    backend: Annotated[str, typer.Option(metavar="local|ray", help="Where the trials train.")] = "local",
    address: Annotated[str | None, typer.Option(metavar="ADDRESS", help="With --backend ray: an existing cluster "
                                                                        "(default: a local Ray instance).")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print the best settings as one JSON object.")] = False,
) -> None:
    """Hyperparameter search over Table 3.2 (section 3.4), resumable."""
    from mobipush.models.training import TrainConfig
    from mobipush.models.workflow import TUNE_BACKENDS, optuna_search, sequential_search

    if strategy not in ("sequential", "optuna"):
        raise BadInput(f"--strategy {strategy!r} must be sequential or optuna")
    check_positive(trials=trials, workers=workers)
    if backend not in TUNE_BACKENDS:
        raise BadInput(f"--backend {backend!r}: choose one of {', '.join(TUNE_BACKENDS)}")
    if address is not None and backend != "ray":
        raise BadInput("--address needs --backend ray")
    tc = TrainConfig(epochs=epochs, patience=patience)
    _open_dataset(data)

    def say(name, value, score):
        if not as_json:
            typer.echo(f"{name}={value}: validation NLL {score:.4f} nats")

    with on_interrupt(f"finished trials are kept in {out}; rerun to continue"):
        if strategy == "sequential":
            summary = sequential_search(data, out, tc, progress=say, workers=workers, backend=backend,
                                        address=address)
        else:
            summary = optuna_search(data, out, trials, tc, progress=say, workers=workers, backend=backend,
                                    address=address)
    if as_json:
        emit_json(summary)
    else:
        typer.echo(f"best: {summary['best']} (validation NLL {summary['validation_nll']:.4f} nats)")


@command("learn", "models")
def learn_command(
    out: Annotated[Path, typer.Option(metavar="DIR", help="Learning folder (a rerun continues it).")],
    obj: Annotated[str, typer.Option("--obj", metavar="SPEC", help=OBJECT_HELP)] = "box",
    robot: Annotated[str, typer.Option("--robot", metavar="SPEC", help=ROBOT_HELP)] = "husky",
    rounds: Annotated[int, typer.Option(help="Rounds in all, round 0 (navigation data) included.")] = 3,
    start_episodes: Annotated[int, typer.Option(help="Navigation episodes of round 0.")] = 200,
    episodes_per_round: Annotated[int, typer.Option(help="MPPI episodes of each later round.")] = 100,
    test_episodes: Annotated[int, typer.Option(help="Held-out navigation episodes (20-step error).")] = 60,
    eval_seeds: Annotated[int, typer.Option(help="Closed-loop seeds per goal (from 5000).")] = 3,
    members: Annotated[int, typer.Option(help="Ensemble members.")] = 3,
    warm_epochs: Annotated[int, typer.Option(help="Epochs of each warm-started retraining.")] = 100,
    seed: Annotated[int, typer.Option(help="Seed of collection and training.")] = 0,
    workers: Annotated[int, typer.Option(help="Worker processes (0: all cores).")] = 0,
    plot: Annotated[Path | None, typer.Option(metavar="FILE.png", help="Draw the learning curve.")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print the rounds as one JSON object.")] = False,
) -> None:
    """Learn in the loop (section 6.2): collect with the MPPI, retrain (warm start), evaluate, repeat."""
    import os
    from dataclasses import asdict

    from mobipush.learning import LearnConfig, learn
    from mobipush.viz.learning import plot_learning_rounds

    config = LearnConfig(obj=obj, robot=robot, rounds=rounds, start_episodes=start_episodes,
                         episodes_per_round=episodes_per_round, test_episodes=test_episodes, eval_seeds=eval_seeds,
                         members=members, warm_epochs=warm_epochs, seed=seed)
    if workers < 0:
        raise BadInput(f"--workers={workers} must be >= 0")
    with progress_bar(quiet=as_json) as bar:
        task = bar.add_task("learning", total=rounds, info="")

        def progress(message: str) -> None:
            done = int(message.split()[1].rstrip(":")) if message.startswith("round ") else 0
            bar.update(task, completed=done, info=message)

        with on_interrupt(f"finished rounds are kept in {out}; rerun the command to continue"):
            rounds_done = learn(config, out, workers=workers or os.cpu_count() or 1, progress=progress)
        bar.update(task, completed=len(rounds_done))
    if plot is not None:
        plot_learning_rounds({obj: rounds_done}, plot)
    report({"out": str(out), "rounds": [asdict(r) | {"seconds": round(r.seconds, 1)} for r in rounds_done]}
           if as_json else {"out": str(out), **{f"round {r.round}": (
               f"{r.samples} samples, 20-step error {r.position_error_mm:.1f} mm, success {r.success:.2f}, "
               f"accuracy {r.accuracy:.3f} m, {r.seconds:.0f} s") for r in rounds_done}}, as_json)


@command("learn-curve", "models")
def learn_curve_command(
    runs: Annotated[list[Path], typer.Argument(metavar="DIR...", help="Folders of `mobipush learn`.")],
    out: Annotated[Path, typer.Option(metavar="PNG", help="Figure to write.")],
    as_json: Annotated[bool, typer.Option("--json", help="Print the rounds as one JSON object.")] = False,
) -> None:
    """Plot the learning curves of one or more `mobipush learn` folders on one figure, one line per object."""
    import json

    from mobipush.learning import finished_rounds
    from mobipush.viz.learning import plot_learning_rounds

    curves = {}
    for run in runs:
        rounds = finished_rounds(run)
        if not rounds:
            raise BadInput(f"learn-curve: {run} has no finished round (rounds/0/round.json)")
        settings = json.loads((run / "learn.json").read_text()) if (run / "learn.json").is_file() else {}
        curves[settings.get("obj", run.name)] = rounds
    plot_learning_rounds(curves, out)
    report({"out": str(out), "runs": {label: [{"round": r.round, "samples": r.samples, "success": r.success,
                                                "accuracy": r.accuracy, "position_error_mm": r.position_error_mm}
                                               for r in rounds] for label, rounds in curves.items()}}, as_json)


@command("new-object", "models")
def new_object_command(
    obj: Annotated[str, typer.Option("--obj", metavar="SPEC", help=OBJECT_HELP)],
    out: Annotated[Path, typer.Option(metavar="DIR", help="Folder for the data, the model and its benchmark.")],
    episodes: Annotated[int, typer.Option(help="Navigation episodes to collect (the thesis: 422).")] = 422,
    rounds: Annotated[int, typer.Option(help="Learning rounds; more than 1 adds MPPI data (mobipush learn).")] = 1,
    eval_seeds: Annotated[int, typer.Option(help="Benchmark seeds per goal of Figure 4.6 (from 5000).")] = 5,
    test_episodes: Annotated[int, typer.Option(help="Held-out navigation episodes (20-step error).")] = 60,
    epochs: Annotated[int, typer.Option(help="Maximum training epochs (early stopping).")] = 300,
    samples: Annotated[int | None, typer.Option(help="MPPI samples K (default: the controller's 256).")] = None,
    robot: Annotated[str, typer.Option("--robot", metavar="SPEC", help=ROBOT_HELP + " The data, the model and "
                                                                                    "the benchmark are that "
                                                                                    "robot's.")] = "husky",
    workers: Annotated[int, typer.Option(help="Worker processes (0: all cores).")] = 0,
    as_json: Annotated[bool, typer.Option("--json", help="Print the result as one JSON object.")] = False,
) -> None:
    """From an object spec to a trained model and a benchmark: collect, train, evaluate, push the six goals."""
    import os
    import time
    from dataclasses import asdict

    from mobipush.learning import LearnConfig, learn

    config = LearnConfig(obj=obj, rounds=rounds, start_episodes=episodes, eval_seeds=eval_seeds,
                         test_episodes=test_episodes, epochs=epochs, samples=samples, robot=robot)
    if workers < 0:
        raise BadInput(f"--workers={workers} must be >= 0")
    started = time.monotonic()
    with progress_bar(quiet=as_json) as bar:
        task = bar.add_task(f"new object {obj}", total=rounds, info="")
        with on_interrupt(f"finished steps are kept in {out}; rerun the command to continue"):
            done = learn(config, out, workers=workers or os.cpu_count() or 1,
                         progress=lambda message: bar.update(task, info=message))
        bar.update(task, completed=len(done))
    last = done[-1]
    model = out / "rounds" / str(last.round) / "model"
    robot_flag = "" if robot == "husky" else f" --robot '{robot}'"
    result = {"object": obj, **({"robot": robot} if robot != "husky" else {}), "model": str(model),
              "episodes": last.episodes, "samples": last.samples,
              "position_error_mm_at_20_steps": round(last.position_error_mm, 2), "success": last.success,
              "accuracy": last.accuracy, "collect_seconds": round(sum(r.collect_seconds for r in done), 1),
              "train_seconds": round(sum(r.train_seconds for r in done), 1),
              "evaluate_seconds": round(sum(r.evaluate_seconds for r in done), 1),
              "wall_seconds": round(time.monotonic() - started, 1),
              "use_it": f"mobipush push --obj '{obj}'{robot_flag} --model {model} --goal 3,0"}
    report(result | {"rounds": [asdict(r) for r in done]} if as_json else result, as_json)


@command("train-sac", "models")
def train_sac_command(
    out: Annotated[Path, typer.Option(metavar="DIR", help="Training folder: policy.zip (best), policy.json, "
                                                          "checkpoint/.")],
    timesteps: Annotated[int, typer.Option(help="Total environment steps (the thesis: 1,000,000).")] = 1_000_000,
    seed: Annotated[int, typer.Option(help="Seed of SB3 and the environments.")] = 0,
    obj: Annotated[str, typer.Option("--obj", metavar="SPEC", help="Object of the training world.")] = "box",
    limits: Annotated[str, typer.Option(metavar="sim|real", help="Limit profile (Table 4.3).")] = "sim",
    eval_freq: Annotated[int, typer.Option(help="Evaluate every this many steps.")] = 10_000,
    eval_episodes: Annotated[int, typer.Option(help="Episodes per evaluation.")] = 12,
    checkpoint_freq: Annotated[int, typer.Option(help="Save a resumable checkpoint every this many steps.")] = 20_000,
    fresh: Annotated[bool, typer.Option("--fresh", help="Start over instead of continuing DIR/checkpoint.")] = False,
    device: Annotated[str, typer.Option(metavar="cpu|cuda", help="Torch device.")] = "cpu",
    hyper: Annotated[list[str] | None, typer.Option(
        "--hyper", metavar="NAME=VALUE", help="Override an SB3 SAC default (learning_rate, batch_size, "
        "buffer_size, learning_starts, tau, gamma, train_freq, gradient_steps, width, layers); repeatable.")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print a summary as one JSON object.")] = False,
) -> None:
    """Train the SAC baseline on mobipush/Push-v0 (section 4.2.2); Ctrl-C saves a checkpoint to resume from."""
    from mobipush.envs.sac_training import SACTrainConfig, parse_hyperparameters, train_sac

    config = SACTrainConfig(timesteps=timesteps, seed=seed, obj=obj, limits=limits, eval_freq=eval_freq,
                            eval_episodes=eval_episodes, checkpoint_freq=checkpoint_freq, device=device,
                            hyperparameters=parse_hyperparameters(hyper or []))
    with progress_bar(quiet=as_json) as bar:
        task = bar.add_task("training SAC", total=timesteps, info="")
        result = train_sac(config, out, resume=not fresh, progress=lambda done, total, best: bar.update(
            task, completed=done, info=f"best evaluation reward {best:.1f}"))
    report({"out": str(out), "timesteps": result.timesteps, "train_seconds": round(result.seconds, 1),
            "best_mean_reward": result.best_mean_reward, "best_success_rate": result.best_success_rate,
            "interrupted": result.interrupted}, as_json)
    if result.interrupted:
        raise Interrupted(f"the checkpoint in {out} resumes on the next run")


@command("sac-curve", "models")
def sac_curve_command(
    runs: Annotated[list[Path], typer.Argument(metavar="DIR...", help="SAC training folders (their evaluations.npz).")],
    out: Annotated[Path, typer.Option(metavar="PNG", help="Figure to write.")],
    as_json: Annotated[bool, typer.Option("--json", help="Print a summary as one JSON object.")] = False,
) -> None:
    """Plot the learning curve of one or more SAC runs (evaluation reward and success against steps)."""
    import numpy as np

    from mobipush.envs.sac_training import read_learning_curve
    from mobipush.viz.sac import plot_learning_curves

    curves = {run.name: read_learning_curve(run) for run in runs}
    plot_learning_curves(curves, out)
    report({"out": str(out), "runs": {
        name: {"evaluations": int(len(log["timesteps"])), "last_timestep": int(log["timesteps"][-1]) if len(
            log["timesteps"]) else 0, "best_mean_reward": float(np.max(log["results"].mean(axis=1))) if len(
            log["timesteps"]) else None} for name, log in curves.items()}}, as_json)
