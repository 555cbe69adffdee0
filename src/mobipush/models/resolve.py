"""Which checkpoint a model spec names, and loading it: what a controller needs of the models package, without
the trainer or the dataset format (a robot running the MPPI imports this, not :mod:`mobipush.models.workflow`)."""

from __future__ import annotations

from pathlib import Path

from mobipush.core.assets import DEFAULT_MODEL, MODEL_ASSETS, MODEL_RECIPES, asset_path, object_model_names, shipped_models
from mobipush.errors import InputError
from mobipush.models.checkpoint import load


def model_folder(spec: str | Path, obj: str | None = None, robot: str = "husky", limits: str = "sim") -> Path:
    """The checkpoint folder of a model spec.

    Args:
        spec: a checkpoint folder; the name of a shipped model (``box-sim``, ``cylinder-learned``, ...);
            ``default``: the best shipped model of ``obj``'s preset (``cylinder`` -> ``cylinder-learned``,
            else ``cylinder-sim``), else the box model; or ``navigation``: the preset's model trained on
            navigation data alone (``cylinder-sim``), else the box model.
        obj: the object spec being pushed (only ``default`` and ``navigation`` read it).
        robot: the robot spec pushing it (only the recipes read it): for another robot than the Husky the
            recipes take that robot's shipped models (``box-jackal-learned``) and have no fallback, since the
            Husky's models do not fit another bumper.
        limits: the limit profile pushed under (only the recipes read it): under ``real`` they prefer the
            model trained on that profile's data (``box-real``), and an object without a preset falls back on
            the box's model of that profile.

    Raises:
        InputError: ``spec`` is neither an existing folder nor a shipped model's name (it names them), or a recipe
            finds no shipped model for ``robot`` (it says how to grow one).
    """
    text = str(spec)
    if text in MODEL_RECIPES:
        preset = str(obj) if obj is not None and ":" not in str(obj) else None  # parametrised specs have none
        shipped = shipped_models()
        robot = str(robot)
        recipe = text if preset or robot != "husky" else "navigation"  # no preset: the box's navigation model
        names = object_model_names(preset or "box", recipe, robot, limits) if ":" not in robot else ()
        own = [name for name in names if name in shipped]
        if robot != "husky" and not own:
            raise InputError(f"no shipped model of object {obj or 'box'!r} for robot {robot!r} (model {text!r}); "
                             f"grow one: mobipush learn --robot {robot} --obj {obj or 'box'} --out DIR, then "
                             f"--model DIR/model")
        return asset_path(f"{MODEL_ASSETS}/{own[0]}" if own else DEFAULT_MODEL)
    path = Path(text)
    if path.is_dir():
        return path
    if text in shipped_models():
        return asset_path(f"{MODEL_ASSETS}/{text}")
    if "/" not in text and "\\" not in text:
        raise InputError(f"model {text!r} is neither a checkpoint folder nor a shipped model "
                         f"({', '.join([*MODEL_RECIPES, *shipped_models()])})")
    return path  # a missing folder: load() names what is missing


def load_model(spec: str | Path, device: str = "cpu", obj: str | None = None, robot: str = "husky",
               limits: str = "sim"):
    """Load a model spec (:func:`model_folder`: a checkpoint folder, a shipped model's name, or ``default``:
    ``obj``'s own shipped model for ``robot`` and ``limits``, else, for the Husky, the box model)."""
    return load(model_folder(spec, obj, robot, limits), device)


def default_model(device: str = "cpu"):
    """The shipped model: a 3-member probabilistic ensemble trained on the shipped dataset (package data)."""
    return load(asset_path(DEFAULT_MODEL), device)
