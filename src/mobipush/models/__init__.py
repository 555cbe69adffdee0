"""Learned object dynamics (section 3.2): probabilistic ensembles, comparison networks, an analytical model.

The names below load their module on first use (PEP 562), so a controller that only loads a checkpoint
(:mod:`mobipush.models.resolve`, :mod:`mobipush.models.checkpoint`) never imports the trainer or the dataset
format (pyarrow).
"""

import importlib

_WHERE = {
    "QuasiStaticPushModel": "analytical", "CheckpointError": "checkpoint", "load": "checkpoint", "save": "checkpoint",
    "LSTMDynamics": "comparison", "MixtureDensityNetwork": "comparison", "EnsembleConfig": "ensemble",
    "GaussianEnsemble": "ensemble", "Prediction": "ensemble", "ensemble_moments": "ensemble",
    "gaussian_nll": "ensemble", "FusedEnsemble": "interface", "StepDynamics": "interface", "model_input": "interface",
    "TrainConfig": "training", "fit": "training", "default_model": "resolve", "load_model": "resolve",
}


def __getattr__(name: str):
    if name in _WHERE:
        return getattr(importlib.import_module(f"mobipush.models.{_WHERE[name]}"), name)
    raise AttributeError(f"module 'mobipush.models' has no attribute {name!r}")


__all__ = sorted(_WHERE)
