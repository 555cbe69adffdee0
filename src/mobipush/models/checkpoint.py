"""Model checkpoints: a folder with ``weights.safetensors`` and ``config.json`` (no pickle).

``config.json`` holds the format version, the model kind and architecture, the normalisation statistics
(for reading; the weights file carries the same values as buffers, which are what is loaded), the weights'
SHA-256 and free-form metadata: training writes the data's manifest hash, the split, the train settings
and the test metrics there.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import tempfile
from pathlib import Path

import torch
from safetensors import SafetensorError
from safetensors.torch import load_file, save_file

from mobipush.errors import InputError
from mobipush.models.analytical import QuasiStaticPushModel
from mobipush.models.comparison import LSTMConfig, LSTMDynamics, MDNConfig, MixtureDensityNetwork
from mobipush.models.ensemble import EnsembleConfig, GaussianEnsemble
from mobipush.spec.objects import ObjectSpec
from mobipush.spec.robot import RobotGeometry

FORMAT = "mobipush-model"
FORMAT_VERSION = 1
WEIGHTS_FILE = "weights.safetensors"
CONFIG_FILE = "config.json"
_KINDS = {
    "ensemble": (GaussianEnsemble, EnsembleConfig),
    "lstm": (LSTMDynamics, LSTMConfig),
    "mdn": (MixtureDensityNetwork, MDNConfig),
}
_WEIGHTLESS = {"analytical"}
"""Kinds whose checkpoint is its ``config.json`` alone (the analytical model has parameters, no weights)."""


class CheckpointError(InputError):
    """A missing, truncated or mismatched checkpoint; the message names the file."""


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def save(model, directory: str | Path, metadata: dict | None = None) -> Path:
    """Write ``model`` to ``directory`` atomically (a temporary folder, then renamed into place)."""
    if model.kind not in _KINDS and model.kind not in _WEIGHTLESS:
        raise CheckpointError(f"models of kind {model.kind!r} cannot be saved")
    directory = Path(directory)
    directory.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{directory.name}.", dir=directory.parent))
    try:
        if model.kind in _WEIGHTLESS:
            config = {"format": FORMAT, "version": FORMAT_VERSION, "kind": model.kind,
                      "architecture": model.to_dict(), "metadata": metadata or {}}
            (tmp / CONFIG_FILE).write_text(json.dumps(config, indent=2, sort_keys=True) + "\n")
            _replace_folder(tmp, directory)
            return directory
        tensors = {k: v.detach().cpu().contiguous() for k, v in model.state_dict().items()}
        save_file(tensors, str(tmp / WEIGHTS_FILE))
        normalisation = {name: getattr(model, name).detach().cpu().tolist()
                         for name in ("input_mean", "input_std", "output_mean", "output_std")}
        config = {"format": FORMAT, "version": FORMAT_VERSION, "kind": model.kind,
                  "architecture": model.config.to_dict(), "normalisation": normalisation,
                  "weights_sha256": _sha256(tmp / WEIGHTS_FILE), "metadata": metadata or {}}
        (tmp / CONFIG_FILE).write_text(json.dumps(config, indent=2, sort_keys=True) + "\n")
        _replace_folder(tmp, directory)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return directory


def _replace_folder(tmp: Path, directory: Path) -> None:
    """Move the finished ``tmp`` folder to ``directory``, replacing an older checkpoint there."""
    if directory.exists():
        old = directory.with_name(f".{directory.name}.old")
        shutil.rmtree(old, ignore_errors=True)
        os.replace(directory, old)
        os.replace(tmp, directory)
        shutil.rmtree(old)
    else:
        os.replace(tmp, directory)


def _load_analytical(directory: Path, config: dict) -> QuasiStaticPushModel:
    arch = config.get("architecture", {})
    try:
        model = QuasiStaticPushModel(ObjectSpec(**arch["spec"]), RobotGeometry.from_record(arch["robot"]),
                                     pusher_friction=float(arch["pusher_friction"]),
                                     contact_tolerance=float(arch["contact_tolerance"]), dt=float(arch["dt"]))
    except (TypeError, KeyError, ValueError, InputError) as err:
        raise CheckpointError(f"checkpoint {directory}: bad analytical model in {CONFIG_FILE}: {err}") from None
    model.metadata = config.get("metadata", {})
    return model


def read_config(directory: str | Path) -> dict:
    """The checkpoint's ``config.json``, validated."""
    path = Path(directory) / CONFIG_FILE
    if not path.is_file():
        raise CheckpointError(f"checkpoint {directory}: {CONFIG_FILE} is missing")
    try:
        config = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise CheckpointError(f"checkpoint {path} is not valid JSON: {err}") from None
    if not isinstance(config, dict) or config.get("format") != FORMAT:
        raise CheckpointError(f"checkpoint {path} is not a {FORMAT} checkpoint")
    if config.get("version") != FORMAT_VERSION:
        raise CheckpointError(f"checkpoint {path} has version {config.get('version')}, expected {FORMAT_VERSION}")
    if config.get("kind") not in _KINDS and config.get("kind") not in _WEIGHTLESS:
        raise CheckpointError(f"checkpoint {path} has unknown model kind {config.get('kind')!r}")
    return config


def load(directory: str | Path, device: str | torch.device = "cpu"):
    """Load a checkpoint written by :func:`save`.

    Raises:
        CheckpointError: missing or corrupt files, a hash mismatch, or weights that do not fit the config.
    """
    directory = Path(directory)
    config = read_config(directory)
    if config["kind"] in _WEIGHTLESS:
        return _load_analytical(directory, config)
    weights = directory / WEIGHTS_FILE
    if not weights.is_file():
        raise CheckpointError(f"checkpoint {directory}: {WEIGHTS_FILE} is missing")
    if _sha256(weights) != config.get("weights_sha256"):
        raise CheckpointError(f"checkpoint {weights} does not match its recorded hash (truncated or modified)")
    cls, config_cls = _KINDS[config["kind"]]
    try:
        model = cls(config_cls(**config["architecture"]))
    except (TypeError, KeyError, InputError) as err:
        raise CheckpointError(f"checkpoint {directory}: bad architecture in {CONFIG_FILE}: {err}") from None
    try:
        model.load_state_dict(load_file(str(weights)))
    except (SafetensorError, RuntimeError, OSError) as err:
        raise CheckpointError(f"checkpoint {weights} does not fit its architecture: {err}") from None
    model.metadata = config.get("metadata", {})
    for p in model.parameters():
        p.requires_grad_(False)
    return model.to(device).eval()
