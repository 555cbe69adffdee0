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


def main() -> None:
    """Entry point with the project's exit codes: 2 for bad input, 1 for internal failures."""
    try:
        app()  # standalone mode: usage errors already exit with 2
    except InputError as err:
        typer.echo(f"error: {err}", err=True)
        sys.exit(2)


if __name__ == "__main__":
    main()
