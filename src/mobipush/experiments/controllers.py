"""Build controllers by name for the episode runner and the CLI (``--controller mppi|adaptive|sac``)."""

from __future__ import annotations

from pathlib import Path

from mobipush.errors import InputError

CONTROLLERS = ("mppi", "adaptive", "sac")
DEFAULT_POLICY_DIR = Path(__file__).resolve().parents[3] / "assets" / "policies" / "sac-box-sim"
"""The shipped SAC policy (``mobipush train-sac``; README, "The baselines")."""


def make_controller(name: str, model: str = "default", samples: int | None = None, limits: str = "sim",
                    seed: int = 0, device: str = "cpu", policy: str = "default", obj: str = "box"):
    """A fresh controller.

    Args:
        name: ``mppi`` (PushingMPPI), ``adaptive`` (Krivic et al.) or ``sac`` (the SB3 policy).
        model: checkpoint folder or ``default`` (mppi).
        samples: MPPI samples K (mppi; default: the tuned K).
        limits: limit profile name.
        seed: seed of the controller's own randomness (mppi sampling).
        device: torch device (mppi, sac).
        policy: SAC policy folder or ``default`` (the shipped one).
        obj: the object spec being pushed: the adaptive controller pushes cylinders along the robot-object
            line (Krivic et al.'s disc) and boxes along their face normal.
    """
    if name == "mppi":
        from mobipush.control.pushing import PushingConfig, PushingMPPI, default_mppi_config
        from mobipush.models.workflow import load_model

        overrides = {"seed": seed, "device": device}
        if samples is not None:
            overrides["samples"] = samples
        return PushingMPPI(load_model(model, device), default_mppi_config(**overrides), PushingConfig(limits=limits))
    if name == "adaptive":
        from mobipush.control.adaptive import AdaptiveConfig, AdaptivePushing
        from mobipush.world.objects import parse_object_spec

        direction = "line" if parse_object_spec(obj).kind == "cylinder" else "face"
        return AdaptivePushing(AdaptiveConfig(limits=limits, push_direction=direction))
    if name == "sac":
        from mobipush.control.sac import SACPushing

        return SACPushing(DEFAULT_POLICY_DIR if policy == "default" else Path(policy), limits=limits, device=device)
    raise InputError(f"unknown controller {name!r}; available: {', '.join(CONTROLLERS)}")
