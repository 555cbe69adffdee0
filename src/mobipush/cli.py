"""The ``mobipush`` command line. Each command is a thin adapter over the library."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import Annotated

import typer

from mobipush.errors import BadInput, InputError

app = typer.Typer(
    add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
    help="Learning-based pushing with a mobile robot.",
)


def _fail(message: str) -> None:
    typer.echo(f"error: {message}", err=True)
    raise typer.Exit(code=2)


def _emit_json(obj: dict) -> None:
    typer.echo(json.dumps(obj, default=float))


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
    out: Annotated[Path, typer.Option(help="Folder for the pictures and metrics.")] = Path("mobipush-demo"),
    seconds: Annotated[float, typer.Option(help="Length of the scripted push [s].")] = 6.0,
) -> None:
    """The main job on shipped defaults: a scripted straight push of the thesis box, with pictures."""
    from mobipush.demo import run_scripted_demo

    if not 0 < seconds <= 60:
        _fail(f"--seconds={seconds} must be in (0, 60]")
    result = run_scripted_demo(out, seconds=seconds)
    for key, value in result.items():
        typer.echo(f"{key:>22}: {value}")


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
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeRemainingColumn

    from mobipush.data import CollectionConfig
    from mobipush.data import collect as run_collection
    from mobipush.data.policies import make_policy
    from mobipush.robot import limit_profile

    config = CollectionConfig(episodes=episodes, seed=seed, obj=obj, policy=policy, limits=limits)
    make_policy(policy, limit_profile(limits))  # reject a bad policy before any work starts
    if workers < 0:
        raise BadInput(f"--workers={workers} must be >= 0")
    columns = ("[progress.description]{task.description}", BarColumn(), MofNCompleteColumn(), TimeRemainingColumn())
    with Progress(*columns, transient=as_json) as bar:
        task = bar.add_task("collecting", total=episodes)
        try:
            manifest = run_collection(config, out, workers=workers or None, resume=resume,
                                      progress=lambda done, total: bar.update(task, completed=done))
        except KeyboardInterrupt:
            typer.echo(f"interrupted: finished episodes are kept in {out}; rerun with --resume", err=True)
            raise typer.Exit(code=130) from None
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
    if as_json:
        _emit_json(info)
    else:
        for key, value in info.items():
            typer.echo(f"{key:>16}: {value}")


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
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
) -> None:
    """Time one MPPI control step against the bare forward passes and pytorch-mppi."""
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
    result = bench_mppi(samples, horizon, members, device=device, model=ensemble, repeats=repeats,
                        with_pytorch_mppi=not skip_pytorch_mppi, matmul_dtype=matmul_dtype)
    if as_json:
        _emit_json(result)
    else:
        for key, value in result.items():
            typer.echo(f"{key:>26}: {value}")


def main() -> None:
    """Entry point with the project's exit codes: 2 for bad input, 1 for internal failures."""
    try:
        app()  # standalone mode: usage errors already exit with 2
    except InputError as err:
        typer.echo(f"error: {err}", err=True)
        sys.exit(2)


if __name__ == "__main__":
    main()
