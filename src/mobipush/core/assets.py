"""The shipped dataset, model and policy: package data, found wherever the package is installed."""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path

from mobipush.errors import InputError

DEFAULT_DATASET = "datasets/box-sim"
DEFAULT_MODEL = "models/box-sim"
DEFAULT_POLICY = "policies/sac-box-sim"
MODEL_ASSETS = "models"
"""Shipped dynamics models live in ``models/<name>``: ``<preset>-sim`` is an object preset's model trained on
navigation data alone (Table B.1's recipe), ``<preset>-learned`` one grown by ``mobipush learn`` (navigation
data, then rounds of the MPPI's own pushes), ``<preset>-real`` one trained on navigation data collected under the
real robot's limits (``collect --limits real``: the slower base's pushes); all with the Husky. A model of another
preset robot has the robot's name after the object's: ``box-jackal-learned``."""


MODEL_RECIPES = ("default", "navigation")
"""Model specs that name a recipe rather than a model: resolved per object (:func:`object_model_names`)."""


def object_model_names(preset: str, recipe: str = "default", robot: str = "husky",
                       limits: str = "sim") -> tuple[str, ...]:
    """The shipped model names an object preset may have, in the order they are preferred.

    Args:
        preset: an object preset (``cylinder``).
        recipe: ``default`` (``cylinder-learned``, then ``cylinder-sim``) or ``navigation`` (``cylinder-sim``
            only: the model made from navigation data alone).
        robot: the robot preset pushing it: another than the Husky puts its name after the object's
            (``box-jackal-learned``).
        limits: the limit profile pushed under: ``real`` puts the model trained on that profile's navigation
            data first (``box-real``), for either recipe.
    """
    stem = preset if robot == "husky" else f"{preset}-{robot}"
    profile = (f"{stem}-real",) if limits == "real" else ()
    if recipe == "navigation":
        return (*profile, f"{stem}-sim")
    return (*profile, f"{stem}-learned", f"{stem}-sim")


def shipped_models() -> list[str]:
    """Names of the dynamics models this installation ships (``box-sim``, ...)."""
    root = Path(str(files("mobipush") / "assets" / MODEL_ASSETS))
    return sorted(p.name for p in root.iterdir() if (p / "config.json").is_file()) if root.is_dir() else []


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
