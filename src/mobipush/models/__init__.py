"""Learned object dynamics: probabilistic ensembles (section 3.2) and their checkpoints."""

from mobipush.models.checkpoint import CheckpointError, load, save
from mobipush.models.ensemble import EnsembleConfig, GaussianEnsemble, ensemble_moments

__all__ = ["CheckpointError", "EnsembleConfig", "GaussianEnsemble", "ensemble_moments", "load", "save"]
