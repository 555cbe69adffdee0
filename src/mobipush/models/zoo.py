"""Every dynamics model by name, with the training settings of Table 5.1 and Appendix A."""

from __future__ import annotations

from dataclasses import replace

from mobipush.errors import InputError
from mobipush.models.analytical import QuasiStaticPushModel
from mobipush.models.comparison import LSTMConfig, LSTMDynamics, MDNConfig, MixtureDensityNetwork
from mobipush.models.ensemble import EnsembleConfig, GaussianEnsemble
from mobipush.models.training import TrainConfig
from mobipush.spec.objects import ObjectSpec

ARCHITECTURES = {
    "pe-ensemble": "ensemble of probabilistic MLPs (3 by default; the thesis model)",
    "pnn": "one probabilistic MLP",
    "det-mlp": "one deterministic MLP",
    "det-ensemble": "ensemble of deterministic MLPs (3 by default)",
    "lstm": "4 LSTM layers of 128 + linear 128 (Appendix A)",
    "mdn": "3 layers of 128 + 35 Gaussians (Appendix A)",
    "analytical": "quasi-static, ellipsoidal limit surface (Lynch et al. 1992)",
}

_ENSEMBLES = {
    "pe-ensemble": dict(probabilistic=True),
    "pnn": dict(members=1, probabilistic=True),
    "det-mlp": dict(members=1, probabilistic=False),
    "det-ensemble": dict(probabilistic=False),
}
"""What each MLP architecture fixes; the ensembles take their member count from the EnsembleConfig (3 unless
``--members`` says otherwise), the single networks have one."""


def build(name: str, manifest: dict | None = None, ensemble: EnsembleConfig | None = None):
    """A fresh model of architecture ``name`` (the analytical one needs the dataset's ``manifest``)."""
    if name in _ENSEMBLES:
        return GaussianEnsemble(replace(ensemble or EnsembleConfig(), **_ENSEMBLES[name]))
    if name == "lstm":
        return LSTMDynamics(LSTMConfig())
    if name == "mdn":
        return MixtureDensityNetwork(MDNConfig())
    if name == "analytical":
        if manifest is None:
            raise InputError("the analytical model needs the dataset manifest (object and bumper)")
        obj = manifest["object"]
        spec = ObjectSpec(**obj)
        friction = manifest.get("collection", {}).get("bumper_friction", 0.2)
        return QuasiStaticPushModel(spec, pusher_friction=friction)
    raise InputError(f"unknown architecture {name!r}; choose one of {', '.join(ARCHITECTURES)}")


def train_config(name: str, base: TrainConfig | None = None) -> TrainConfig:
    """Appendix A's learning rates for the LSTM (1e-3) and MDN (1e-4); Table 5.1 for the rest."""
    base = base or TrainConfig()
    if name == "lstm":
        return replace(base, lr=1e-3)
    if name == "mdn":
        return replace(base, lr=1e-4)
    return base
