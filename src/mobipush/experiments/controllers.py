"""Build controllers by name for the episode runner and the CLI (``--controller mppi|...``)."""

from __future__ import annotations

from mobipush.errors import InputError

CONTROLLERS = ("mppi",)


def make_controller(name: str, model: str = "default", samples: int | None = None, limits: str = "sim",
                    seed: int = 0, device: str = "cpu"):
    """A fresh controller: ``mppi`` (PushingMPPI with a checkpoint or the shipped model)."""
    if name == "mppi":
        from mobipush.control.pushing import PushingConfig, PushingMPPI, default_mppi_config
        from mobipush.models.workflow import load_model

        overrides = {"seed": seed, "device": device}
        if samples is not None:
            overrides["samples"] = samples
        return PushingMPPI(load_model(model, device), default_mppi_config(**overrides), PushingConfig(limits=limits))
    raise InputError(f"unknown controller {name!r}; available: {', '.join(CONTROLLERS)}")
