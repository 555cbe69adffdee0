"""Every command's help reads well at any terminal width: no type placeholders for flags, nothing cut off, every
default shown, and ``mobipush --help`` lists each command once under its group."""

import re

import pytest
from typer.core import TyperOption
from typer.testing import CliRunner

from mobipush.cli import app, click_command
from mobipush.cli.app import COMMAND_GROUPS

ROOT = click_command()
COMMANDS = sorted(ROOT.commands)


def render(args, width: int) -> str:
    result = CliRunner().invoke(app, [*args, "--help"], env={"COLUMNS": str(width)}, terminal_width=width)
    assert result.exit_code == 0, result.output
    return result.output


@pytest.mark.parametrize("width", [50, 80, 200])
@pytest.mark.parametrize("name", COMMANDS)
def test_command_help_has_no_placeholders_or_truncation(name, width):
    text = render([name], width)
    assert "<bool>" not in text and "…" not in text
    assert max(len(line) for line in text.splitlines()) <= width  # wrapped to the terminal, not cut
    assert not re.search(r"\s[.,;](\s|$)", text.replace("\n", " ")), "a space before a punctuation mark (eaten markup?)"
    assert "--no-" not in text or name == "bench", "flags are single switches (bench has --no-figures)"
    assert "[default: no-" not in text and "[default: False]" not in text
    flat = " ".join(text.split()).replace("- ", "-")
    options = [p for p in ROOT.commands[name].params if isinstance(p, TyperOption) and not p.is_flag]
    assert options or name == "doctor"  # the check below must see the options
    for param in options:
        if param.default not in (None, "", ()):
            shown = str(param.default)
            assert f"[default: {shown}]" in flat, f"--{param.name}: default {shown!r} not shown"


def test_main_help_groups_every_command_once():
    text = render([], 80)
    headings = [h for h in COMMAND_GROUPS.values()]
    positions = [text.index(f"{h}:") for h in headings]
    assert positions == sorted(positions)
    for name in COMMANDS:
        assert len(re.findall(rf"^  {re.escape(name)}\s", text, flags=re.M)) == 1, name
    assert "..." not in text.split("Usage:")[1].split("\n", 1)[1]  # summaries whole, not cut with "..."


def test_every_command_has_a_group():
    for name, cmd in ROOT.commands.items():
        assert cmd.rich_help_panel in COMMAND_GROUPS, name
