"""What every command shares: the exit codes, Ctrl-C handling, parsing, the progress bar and the reports."""

from __future__ import annotations

import json
import math
from contextlib import contextmanager

import typer

from mobipush.cli.readable import summary_lines
from mobipush.errors import BadInput

OBJECT_HELP = "Object: box, cylinder, extra-box, or a spec such as box:mass=8,friction=0.5."
ROBOT_HELP = ("Robot: husky (round bumper), husky-flat, jackal, or a spec such as "
              "robot:length=0.8,width=0.5,bumper=flat:0.4,v_max=0.4 (keys: length, width, bumper=round:R|flat:W, arc, "
              "v_max, omega_max, accel, mass).")
MODEL_HELP = ("Dynamics model: a checkpoint folder, a shipped model (box-sim, cylinder-learned, ...), default: the "
              "object's learned model, else its navigation-data model, else the box model; or navigation: the "
              "object's navigation-data model (Table B.1's recipe), else the box model.")

INTERRUPT_EXIT = 130
"""Exit status after Ctrl-C (128 + SIGINT), as shells report it."""


class Interrupted(Exception):
    """Ctrl-C stopped a command; the message says what was kept. (Typer turns a bare KeyboardInterrupt into a
    silent exit 130; this one reaches :func:`mobipush.cli.main`, which says so on stderr.)"""


@contextmanager
def on_interrupt(kept: str):
    """Turn Ctrl-C inside the block into :class:`Interrupted` with what was ``kept``."""
    try:
        yield
    except KeyboardInterrupt:
        raise Interrupted(kept) from None


def emit_json(obj: dict) -> None:
    typer.echo(json.dumps(obj, default=float))


def report(obj: dict, as_json: bool) -> None:
    """One JSON object (raw keys, full precision), or one aligned ``label: value`` line per entry with units."""
    if as_json:
        emit_json(obj)
        return
    for line in summary_lines(obj):
        typer.echo(line)


def progress_bar(quiet: bool = False):
    """A rich progress bar; tasks carry an ``info`` field shown after the bar. ``quiet`` clears it at the end.

    Open it only after every option has been validated, so that a refused command draws no bar."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    columns = ("[progress.description]{task.description}", BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
               TextColumn("{task.fields[info]}"))
    return Progress(*columns, transient=quiet)


def parse_xy(text: str, what: str = "goal") -> tuple[float, float]:
    """``"X,Y"`` as two finite floats; BadInput naming ``what`` otherwise."""
    try:
        x, y = (float(v) for v in text.split(","))
    except ValueError:
        raise BadInput(f"{what} {text!r} must look like X,Y") from None
    if not all(math.isfinite(v) for v in (x, y)):
        raise BadInput(f"{what} {text!r} must be finite")
    return x, y


def parse_goal(text: str, what: str = "goal") -> tuple[float, ...]:
    """``"X,Y"`` or ``"X,Y,YAW_DEG"`` (a pose goal, the heading in degrees) as finite floats; BadInput naming
    ``what`` otherwise."""
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        values = ()
    if len(values) not in (2, 3):
        raise BadInput(f"{what} {text!r} must look like X,Y or X,Y,YAW_DEG")
    if not all(math.isfinite(v) for v in values):
        raise BadInput(f"{what} {text!r} must be finite")
    if len(values) == 3 and abs(values[2]) > 360:
        raise BadInput(f"{what} {text!r}: the heading {values[2]:g} must be in [-360, 360] degrees")
    return values


def check_positive(**values: int | float | None) -> None:
    """BadInput naming the first option (``name=value``, underscores for dashes) that is not positive."""
    for name, value in values.items():
        if value is not None and not (math.isfinite(value) and value > 0):
            raise BadInput(f"--{name.replace('_', '-')}={value} must be positive")


def check_device(device: str) -> str:
    """``cpu`` or an available ``cuda[:N]``; BadInput naming ``--device`` otherwise."""
    import torch

    if device == "cpu":
        return device
    if not device.startswith("cuda"):
        raise BadInput(f"--device {device!r}: choose cpu or cuda[:N]")
    if not torch.cuda.is_available():
        raise BadInput(f"--device {device}: CUDA is not available on this machine")
    try:
        index = torch.device(device).index or 0
    except RuntimeError:
        raise BadInput(f"--device {device!r}: choose cpu or cuda[:N]") from None
    if index >= torch.cuda.device_count():
        raise BadInput(f"--device {device}: this machine has {torch.cuda.device_count()} CUDA device(s)")
    return device


def check_episode_options(seed: int, samples: int | None) -> None:
    """BadInput for a negative ``--seed`` or a ``--samples`` below 1."""
    if seed < 0:
        raise BadInput(f"--seed={seed} must be >= 0")
    if samples is not None and samples < 1:
        raise BadInput(f"--samples={samples} must be >= 1")


def pushing_registry(controller: str):
    """The controller registry, once ``controller`` is known to be one of its pushing controllers."""
    from mobipush.registry import default_registry

    registry = default_registry()
    if controller not in registry.names(pushing=True):
        raise BadInput(f"--controller {controller!r}: choose one of {', '.join(registry.names(pushing=True))}")
    return registry


def check_folder_of(option: str, path) -> None:
    """BadInput when the folder ``path`` (a file to write, or None) would go into does not exist."""
    if path is not None and not path.parent.is_dir():
        raise BadInput(f"{option} {path}: folder {path.parent} does not exist")
