"""The ``mobipush`` Typer application and its help: commands listed in groups, plain text that wraps to any
terminal width (no boxes that cut defaults off)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Annotated

import typer
from typer.core import TyperGroup

if TYPE_CHECKING:  # Typer carries its own copy of click; these are its classes
    from typer._click import Context, HelpFormatter

COMMAND_GROUPS: dict[str, str] = {
    "run": "Run a push",
    "data": "Data",
    "models": "Models and policies",
    "experiments": "Experiments and benchmarks",
    "robot": "On the robot (ROS)",
}
"""Help-panel key of each group -> its heading in ``mobipush --help``, in the order shown."""


class GroupedCommands(TyperGroup):
    """Lists the commands under the headings of :data:`COMMAND_GROUPS`, each with its whole one-line summary."""

    def list_commands(self, ctx: Context) -> list[str]:
        return list(self.commands)  # in the order the modules register them, not alphabetical

    def format_commands(self, ctx: Context, formatter: HelpFormatter) -> None:
        grouped: dict[str, list[tuple[str, str]]] = {key: [] for key in COMMAND_GROUPS}
        for name in self.list_commands(ctx):
            cmd = self.get_command(ctx, name)
            if cmd is None or cmd.hidden:
                continue
            group = getattr(cmd, "rich_help_panel", None)
            if group not in grouped:
                raise RuntimeError(f"command {name!r} has no help group; use one of {list(COMMAND_GROUPS)}")
            grouped[group].append((name, cmd.get_short_help_str(limit=10_000)))
        for key, rows in grouped.items():
            if rows:
                with formatter.section(COMMAND_GROUPS[key]):
                    formatter.write_dl(rows)


app = typer.Typer(
    cls=GroupedCommands, add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
    rich_markup_mode=None, context_settings={"max_content_width": 120},
    help="Learning-based pushing with a non-holonomic mobile robot: simulation, learned dynamics, MPPI, baselines, "
         "experiments and ROS.",
)


@app.callback()
def _settings(
    threads: Annotated[int | None, typer.Option(
        help="CPU threads for torch (default 1, or $MOBIPUSH_THREADS; 0: all cores). One thread degrades "
             "gracefully when other processes share the cores.")] = None,
) -> None:
    """Learning-based pushing with a non-holonomic mobile robot: simulation, learned dynamics, MPPI, baselines,
    experiments and ROS."""
    from mobipush.control.threads import use_threads

    use_threads(threads)


def command(name: str, group: str):
    """Register a command under ``name`` in help group ``group`` (a key of :data:`COMMAND_GROUPS`)."""
    if group not in COMMAND_GROUPS:
        raise ValueError(f"unknown help group {group!r}")
    return app.command(name, rich_help_panel=group)
