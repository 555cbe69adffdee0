"""Learned object dynamics (section 3.2): probabilistic ensembles, comparison networks, an analytical model."""

from mobipush.models.analytical import QuasiStaticPushModel
from mobipush.models.checkpoint import CheckpointError, load, save
from mobipush.models.comparison import LSTMDynamics, MixtureDensityNetwork
from mobipush.models.ensemble import EnsembleConfig, GaussianEnsemble, Prediction, ensemble_moments, gaussian_nll
from mobipush.models.training import TrainConfig, fit


def default_model(device: str = "cpu") -> GaussianEnsemble:
    """The shipped model: a 3-member probabilistic ensemble trained on the shipped dataset."""
    from mobipush.models.workflow import default_model as _default

    return _default(device)


__all__ = ["CheckpointError", "EnsembleConfig", "GaussianEnsemble", "LSTMDynamics", "MixtureDensityNetwork",
           "Prediction", "QuasiStaticPushModel", "TrainConfig", "default_model", "ensemble_moments", "fit",
           "gaussian_nll", "load", "save"]
