"""One model for many objects: the object's parameters as extra model inputs, and inferring them online.

A *contextual* ensemble takes eq 3.9's 12 inputs followed by a context ``c`` of :data:`CONTEXT_FEATURES`:
whether the object is a cylinder, its half depth along the push and half face length [m], its mass [kg] and
its floor friction. It is trained on data from many objects (each transition carries its object's context)
and used in two ways:

- :func:`condition`: for an object whose context is known, fold ``c`` into the first layer's bias. The
  result is an ordinary 12-input :class:`~mobipush.models.ensemble.GaussianEnsemble`, exactly equal to the
  contextual one at ``c``, so every consumer (the MPPI rollout, evaluation, sub-ensembles) uses it unchanged.
- :class:`ContextEstimator`: for an object whose mass and friction are unknown, score candidate contexts by the
  ensemble's log-likelihood of the transitions seen so far in this push (the mixture's moment-matched
  Gaussian, eq 3.4-3.5) and keep the best, with a prior that favours the nominal context until the data speak.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import replace

import numpy as np
import torch

from mobipush.errors import InputError
from mobipush.models.ensemble import EnsembleConfig, GaussianEnsemble, ensemble_moments
from mobipush.models.features import Transitions, model_inputs, object_targets
from mobipush.models.interface import MODEL_INPUT_SIZE
from mobipush.spec.objects import ObjectSpec, parse_object_spec

CONTEXT_FEATURES = ("cylinder", "half_depth", "half_face", "mass", "friction")
CONTEXT_SIZE = len(CONTEXT_FEATURES)


def object_context(obj: ObjectSpec | str | dict) -> np.ndarray:
    """The context ``(5,)`` of an object: a spec, a spec string, or a dataset manifest's ``object`` dict."""
    spec = ObjectSpec(**obj) if isinstance(obj, dict) else parse_object_spec(obj)
    return np.array([float(spec.kind == "cylinder"), spec.half_depth, 0.5 * spec.face_length, spec.mass,
                     spec.friction])


def with_context(data: Transitions, context: np.ndarray) -> Transitions:
    """``data`` with ``context (5,)`` appended to every input row: inputs ``(N, 12)`` -> ``(N, 17)``."""
    context = np.asarray(context, dtype=data.inputs.dtype).reshape(1, CONTEXT_SIZE)
    inputs = np.concatenate([data.inputs, np.repeat(context, len(data), axis=0)], axis=1)
    return Transitions(inputs, *data[1:])  # not _replace: Transitions' __len__ counts rows, not fields


def is_contextual(model) -> bool:
    """Whether ``model`` is an ensemble that takes the 5 context inputs after eq 3.9's 12."""
    return isinstance(model, GaussianEnsemble) and model.config.in_dim == MODEL_INPUT_SIZE + CONTEXT_SIZE


def contextual_config(base: EnsembleConfig | None = None) -> EnsembleConfig:
    """An ensemble architecture with the context inputs (``base``'s otherwise)."""
    return replace(base or EnsembleConfig(), in_dim=MODEL_INPUT_SIZE + CONTEXT_SIZE)


@torch.no_grad()
def condition(model: GaussianEnsemble, context: np.ndarray) -> GaussianEnsemble:
    """The 12-input ensemble equal to ``model`` at the fixed ``context (5,)``.

    With the context's normalised and clipped value ``c_n``, the first layer's ``W^T z + b`` splits into
    ``W_s^T z_s + (W_c^T c_n + b)``: the state weights stay, the context's share joins the bias.

    Raises:
        InputError: ``model`` is not contextual (:func:`is_contextual`).
    """
    if not is_contextual(model):
        raise InputError(f"a {type(model).__name__} with {getattr(getattr(model, 'config', None), 'in_dim', '?')} "
                         f"inputs takes no object context (a contextual ensemble has {MODEL_INPUT_SIZE + CONTEXT_SIZE})")
    n = MODEL_INPUT_SIZE
    c = torch.as_tensor(np.asarray(context, dtype=float), dtype=model.input_mean.dtype, device=model.input_mean.device)
    clip = model.config.input_clip
    c_n = ((c - model.input_mean[n:]) / model.input_std[n:]).clamp(-clip, clip)
    plain = GaussianEnsemble(replace(model.config, in_dim=n)).to(model.input_mean.device)
    state = model.state_dict()
    w0 = state["weights.0"]  # (M, 17, h)
    state["biases.0"] = state["biases.0"] + (c_n @ w0[:, n:, :]).unsqueeze(1)
    state["weights.0"] = w0[:, :n, :].clone()
    for name in ("input_mean", "input_std"):
        state[name] = state[name][:n].clone()
    plain.load_state_dict(state)
    for parameter in plain.parameters():
        parameter.requires_grad_(False)
    plain.metadata = {**getattr(model, "metadata", {}), "conditioned_on": dict(zip(CONTEXT_FEATURES,
                                                                                  map(float, context)))}
    return plain.eval()


def candidate_contexts(obj: ObjectSpec | str, masses: np.ndarray | None = None,
                       frictions: np.ndarray | None = None) -> np.ndarray:
    """Contexts ``(C, 5)`` with ``obj``'s shape (measured) and a grid of masses and frictions (not known):
    by default 12 masses log-spaced over 0.5-12 kg and 9 frictions over 0.1-0.9."""
    base = object_context(obj)
    masses = np.geomspace(0.5, 12.0, 12) if masses is None else np.asarray(masses, dtype=float)
    frictions = np.linspace(0.1, 0.9, 9) if frictions is None else np.asarray(frictions, dtype=float)
    grid = np.array([[*base[:3], m, f] for m in masses for f in frictions])
    return grid


class ContextEstimator:
    """Infers an object's context from the transitions of the push so far.

    Args:
        model: a contextual ensemble.
        candidates: contexts ``(C, 5)`` to choose from (:func:`candidate_contexts`).
        prior: the context believed before any data (e.g. the nominal mass and friction); its candidate
            nearest in the normalised context space is favoured by ``prior_weight`` nats.
        window: transitions kept (the latest).
        prior_weight: log-likelihood bonus of the prior's candidate [nats].

    ``observe(robot, obj, command, next_obj)`` adds one transition (world frame, as the state gives it);
    ``estimate()`` returns the best candidate ``(5,)`` and its mean log-likelihood per transition.
    """

    def __init__(self, model: GaussianEnsemble, candidates: np.ndarray, prior: np.ndarray | None = None,
                 window: int = 40, prior_weight: float = 2.0):
        if not is_contextual(model):
            raise InputError("ContextEstimator needs a contextual ensemble (12 + 5 inputs)")
        candidates = np.asarray(candidates, dtype=float)
        if candidates.ndim != 2 or candidates.shape[1] != CONTEXT_SIZE or not len(candidates):
            raise InputError(f"context candidates must be (C, {CONTEXT_SIZE}), got {candidates.shape}")
        if not (isinstance(window, int) and window >= 1) or not (math.isfinite(prior_weight) and prior_weight >= 0):
            raise InputError(f"ContextEstimator window={window!r} must be >= 1 and prior_weight={prior_weight!r} >= 0")
        self.model = model
        self.candidates = candidates
        self._bonus = np.zeros(len(candidates))
        if prior is not None:
            scale = model.input_std[MODEL_INPUT_SIZE:].cpu().numpy()
            self._bonus[int(np.argmin((((candidates - prior) / scale) ** 2).sum(axis=1)))] = prior_weight
        self._inputs: deque[np.ndarray] = deque(maxlen=window)
        self._targets: deque[np.ndarray] = deque(maxlen=window)

    def reset(self) -> None:
        self._inputs.clear()
        self._targets.clear()

    def __len__(self) -> int:
        return len(self._inputs)

    def observe(self, robot: np.ndarray, obj: np.ndarray, command: np.ndarray, next_obj: np.ndarray) -> None:
        """Add one transition: robot ``(5,)``, object ``(6,)`` and command ``(2,)`` at t, object ``(6,)`` at t+1."""
        arrays = [np.asarray(a, dtype=float).reshape(1, -1) for a in (robot, obj, command, next_obj)]
        if not all(np.isfinite(a).all() for a in arrays):
            return  # a NaN state teaches nothing
        self._inputs.append(model_inputs(arrays[0], arrays[1], arrays[2])[0])
        self._targets.append(object_targets(arrays[1], arrays[3])[0])

    @torch.no_grad()
    def log_likelihoods(self) -> np.ndarray:
        """Mean log-likelihood per transition of each candidate ``(C,)`` (0 for all before any data)."""
        if not self._inputs:
            return np.zeros(len(self.candidates))
        z = torch.as_tensor(np.stack(self._inputs), dtype=self.model.input_mean.dtype)
        t = torch.as_tensor(np.stack(self._targets), dtype=z.dtype)
        c = torch.as_tensor(self.candidates, dtype=z.dtype)
        n, k = len(z), len(c)
        x = torch.cat([z.repeat(k, 1), c.repeat_interleave(n, dim=0)], dim=1)  # (C N, 17)
        mu, var = ensemble_moments(*self.model.shared_forward(x))
        var = var.clamp(min=1e-12)
        ll = -0.5 * (((t.repeat(k, 1) - mu) ** 2) / var + torch.log(2 * math.pi * var)).sum(dim=1)
        return ll.reshape(k, n).mean(dim=1).cpu().numpy()

    def estimate(self) -> tuple[np.ndarray, float]:
        """The best candidate ``(5,)`` (the prior's bonus added, spread over the window) and its mean
        log-likelihood."""
        scores = self.log_likelihoods() + self._bonus / max(len(self), 1)
        best = int(np.argmax(scores))
        return self.candidates[best].copy(), float(scores[best])
