"""Learned object dynamics (section 3.2): probabilistic ensembles, comparison networks, an analytical model."""

from mobipush.models.analytical import QuasiStaticPushModel
from mobipush.models.checkpoint import CheckpointError, load, save
from mobipush.models.comparison import LSTMDynamics, MixtureDensityNetwork
from mobipush.models.ensemble import EnsembleConfig, GaussianEnsemble, Prediction, ensemble_moments, gaussian_nll
from mobipush.models.interface import FusedEnsemble, StepDynamics, model_input
from mobipush.models.training import TrainConfig, fit
from mobipush.models.workflow import default_model, load_model

__all__ = ["CheckpointError", "EnsembleConfig", "FusedEnsemble", "GaussianEnsemble", "LSTMDynamics",
           "MixtureDensityNetwork", "Prediction", "QuasiStaticPushModel", "StepDynamics", "TrainConfig",
           "default_model", "ensemble_moments", "fit", "gaussian_nll", "load", "load_model", "model_input", "save"]
