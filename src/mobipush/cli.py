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
