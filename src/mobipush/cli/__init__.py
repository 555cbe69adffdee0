"""The ``mobipush`` command line. Each command is a thin adapter over the library; the modules group them as
``mobipush --help`` shows them (run, data, models, experiments, robot)."""

from __future__ import annotations

import faulthandler
import signal
import sys

import typer

from mobipush.cli import data, doctor, experiments, models, robot, run  # noqa: F401  (registers the commands)
from mobipush.cli.app import app
from mobipush.cli.common import INTERRUPT_EXIT, Interrupted
from mobipush.core.parallel import interrupt_on_sigterm
from mobipush.errors import InputError

__all__ = ["INTERRUPT_EXIT", "app", "click_command", "main"]


def click_command():
    """The app as a click command (what the docs' CLI reference is generated from)."""
    return typer.main.get_command(app)


def main() -> None:
    """Entry point with the project's exit codes: 2 for bad input, 1 for internal failures, 130 after Ctrl-C or
    SIGTERM (both stop the worker processes and keep what finished). ``kill -USR1 PID`` prints every thread's
    stack to stderr and lets the command go on (to see where a long command is)."""
    interrupt_on_sigterm()  # `kill PID` ends a command as Ctrl-C does
    if hasattr(signal, "SIGUSR1"):
        faulthandler.register(signal.SIGUSR1, all_threads=True, chain=False)
    try:
        app()  # standalone mode: usage errors already exit with 2
    except InputError as err:
        typer.echo(f"error: {err}", err=True)
        sys.exit(2)
    except Interrupted as stop:
        _stopping()
        typer.echo(f"interrupted: {stop}", err=True)
        sys.exit(INTERRUPT_EXIT)
    except KeyboardInterrupt:  # outside any command's own handling
        _stopping()
        typer.echo("interrupted", err=True)
        sys.exit(INTERRUPT_EXIT)


def _stopping() -> None:
    """The command has stopped after Ctrl-C: a further SIGINT while the interpreter shuts down (its worker pools,
    atexit hooks) must not turn exit 130 into death by signal.

    Nor must the interrupt's path: CPython remembers a KeyboardInterrupt that left any ``exec`` of source text
    (a dataclass or namedtuple being built while a module imports, say), caught or not, and ``python -m``
    then ends by killing itself with SIGINT instead of exiting 130. Executing source text that finishes
    clears that record."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    exec("pass")  # noqa: S102 -- resets the interpreter's "unhandled KeyboardInterrupt" record (see above)
