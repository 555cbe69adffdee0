"""The shipped dataset, model and policy: package data, found wherever the package is installed."""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path

from mobipush.errors import InputError

DEFAULT_DATASET = "datasets/box-sim"
DEFAULT_MODEL = "models/box-sim"
DEFAULT_POLICY = "policies/sac-box-sim"


def asset_path(name: str) -> Path:
    """The folder of a shipped asset, e.g. ``asset_path("models/box-sim")``.

    Raises:
        InputError: the installation does not contain it (a stripped or zipped install).
    """
    root = files("mobipush") / "assets"
    path = Path(str(root.joinpath(*name.split("/"))))
    if not path.exists():
        raise InputError(f"shipped asset {name!r} is missing from this installation (looked in {path})")
    return path
