"""Exception types shared across the package."""

from __future__ import annotations


class InputError(ValueError):
    """Bad input (a value out of range, a corrupt file, a NaN state): the message names the bad value.

    The CLI reports these as one line on stderr with exit code 2; every other exception is a bug (exit 1).
    """


class BadInput(InputError):
    """A bad command-line argument."""
