"""The command line as one click command, for tools that document or test it (the docs' CLI reference)."""

from mobipush.cli import click_command

mobipush = click_command()
"""The ``mobipush`` command group."""
