"""Build controllers by name for the episode runner and the CLI (``--controller mppi|adaptive|sac``)."""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict
from pathlib import Path

from mobipush.errors import InputError

CONTROLLERS = ("mppi", "adaptive", "sac")
DEFAULT_POLICY_DIR = Path(__file__).resolve().parents[3] / "assets" / "policies" / "sac-box-sim"
"""The shipped SAC policy (``mobipush train-sac``; README, "The baselines")."""


def _mppi_configs(samples: int | None, limits: str, seed: int = 0, device: str = "cpu"):
    from mobipush.control.pushing import PushingConfig, default_mppi_config

    overrides = {"seed": seed, "device": device}
    if samples is not None:
        overrides["samples"] = samples
    return default_mppi_config(**overrides), PushingConfig(limits=limits)


def _adaptive_config(limits: str, obj: str):
    from mobipush.control.adaptive import AdaptiveConfig
    from mobipush.world.objects import parse_object_spec

    direction = "line" if parse_object_spec(obj).kind == "cylinder" else "face"
    return AdaptiveConfig(limits=limits, push_direction=direction)


def _policy_dir(policy: str) -> Path:
    return DEFAULT_POLICY_DIR if policy == "default" else Path(policy)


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
        from mobipush.control.pushing import PushingMPPI
        from mobipush.models.workflow import load_model

        return PushingMPPI(load_model(model, device), *_mppi_configs(samples, limits, seed, device))
    if name == "adaptive":
        from mobipush.control.adaptive import AdaptivePushing

        return AdaptivePushing(_adaptive_config(limits, obj))
    if name == "sac":
        from mobipush.control.sac import SACPushing

        return SACPushing(_policy_dir(policy), limits=limits, device=device)
    raise InputError(f"unknown controller {name!r}; available: {', '.join(CONTROLLERS)}")


def controller_settings(name: str, model: str = "default", samples: int | None = None, limits: str = "sim",
                        policy: str = "default", obj: str = "box") -> dict:
    """The settings that decide how :func:`make_controller` with these arguments behaves, as plain JSON
    (per-episode seeds and the device left out): the configs for mppi and adaptive, the policy file's
    SHA-256 for sac. Episode records keep it, so a resumed suite can tell episodes of other settings."""
    if name == "mppi":
        mppi, pushing = _mppi_configs(samples, limits)
        engine = {k: v for k, v in asdict(mppi).items() if k not in ("seed", "device")}
        settings = {"mppi": engine, "pushing": asdict(pushing), "model": model}
    elif name == "adaptive":
        settings = {"adaptive": asdict(_adaptive_config(limits, obj))}
    elif name == "sac":
        file = _policy_dir(policy) / "policy.zip"
        digest = hashlib.sha256(file.read_bytes()).hexdigest() if file.is_file() else None
        settings = {"sac": {"policy": policy, "sha256": digest, "limits": limits}}
    else:
        raise InputError(f"unknown controller {name!r}; available: {', '.join(CONTROLLERS)}")
    return json.loads(json.dumps(settings))
