"""What a planner needs from a dynamics model, and the model input of eq 3.9.

Every model of :mod:`mobipush.models` (``train --arch ...``) is a :class:`StepDynamics`: one batched step
of the object-frame state change, with a variance where the model has one and a hidden state where it is
recurrent. That is all the MPPI rollout needs (:class:`mobipush.control.push_dynamics.PushRollout`).

An ensemble of MLPs may also be a :class:`FusedEnsemble`: it hands out its layers with the input
normalisation folded in, so the rollout runs its members as plain matmuls in a dtype of its choosing.
"""

from __future__ import annotations

from functools import cached_property
from typing import Any, Protocol, runtime_checkable

import torch

from mobipush.geometry import command_in_object_frame, object_velocity_in_object_frame, robot_in_object_frame

MODEL_INPUT_SIZE = 12
MODEL_OUTPUT_SIZE = 6


def model_input(robot: torch.Tensor, obj: torch.Tensor, command: torch.Tensor) -> torch.Tensor:
    """Eq 3.9: ``[O x_r (6), O x_o (3), O u (3)]``, shape ``(..., 12)``, from robot ``(..., 5)``, object
    ``(..., 6)`` and command ``(..., 2)`` in W."""
    return torch.cat([
        robot_in_object_frame(robot, obj),
        object_velocity_in_object_frame(obj),
        command_in_object_frame(command, robot[..., 2], obj[..., 2]),
    ], dim=-1)


@runtime_checkable
class StepDynamics(Protocol):
    """One batched step of learned (or analytical) object dynamics in the object frame.

    Attributes:
        kind: the model family (``ensemble``, ``lstm``, ``mdn``, ``analytical``).
    """

    kind: str

    def initial_hidden(self, batch: int) -> Any:
        """The recurrent state before the first step of ``batch`` rollouts (None for feed-forward models)."""
        ...

    def rollout_step(self, inputs: torch.Tensor, hidden: Any = None) -> tuple[torch.Tensor, torch.Tensor | None, Any]:
        """Inputs ``(B, 12)`` (eq 3.9) -> object-frame change mean ``(B, 6)``, its variance ``(B, 6)`` or None,
        and the next hidden state."""
        ...


class LayerStack:
    """An ensemble's layers in one dtype: weights ``(M, in, out)`` and biases ``(M, 1, out)`` per layer, with
    per-member views (``member_weights[i][m]`` ``(in, out)``, ``member_biases[i][m]`` ``(out,)``) made on first
    use and kept (the per-member forward pass needs them; training's batched one does not).

    ``input_shift``, ``input_scale`` ``(in,)`` (float32, optional): an input normalisation ``(x - shift) * scale``
    that :meth:`take` applies before the first layer, for stacks whose first layer does not fold it in (the
    low-precision ones, :meth:`FusedEnsemble.folded_layers`)."""

    def __init__(self, weights: list[torch.Tensor], biases: list[torch.Tensor],
                 input_shift: torch.Tensor | None = None, input_scale: torch.Tensor | None = None):
        self.weights, self.biases = weights, biases
        self.input_shift, self.input_scale = input_shift, input_scale

    def take(self, h: torch.Tensor) -> torch.Tensor:
        """Physical inputs ``h (N, in)`` as the first layer takes them: normalised (where this stack keeps the
        normalisation outside) in ``h``'s precision, then cast to the stack's dtype; ``h`` itself when neither
        applies."""
        if self.input_shift is not None:
            h = (h - self.input_shift) * self.input_scale
        return h if h.dtype == self.dtype else h.to(self.dtype)

    @cached_property
    def member_weights(self) -> list[list[torch.Tensor]]:
        return [[w[m] for m in range(w.shape[0])] for w in self.weights]

    @cached_property
    def member_biases(self) -> list[list[torch.Tensor]]:
        return [[b[m, 0] for m in range(b.shape[0])] for b in self.biases]

    @property
    def dtype(self) -> torch.dtype:
        return self.weights[0].dtype

    def workspace(self, batch: int) -> LayerWorkspace:
        """The activation buffers of a per-member forward pass over ``batch`` inputs, made on first use for each
        batch size and kept (so a planner's forward passes allocate nothing)."""
        kept = self.__dict__.setdefault("_workspaces", {})
        if batch not in kept:
            with torch.inference_mode(False):  # normal tensors: usable in and outside inference mode alike
                kept[batch] = LayerWorkspace(self, batch)
        return kept[batch]


class LayerWorkspace:
    """Preallocated activations for :meth:`FusedEnsemble.forward_layers` with one batch size: one hidden buffer
    ``(N, out_i)`` per layer, shared by the members in turn, and the stacked raw output ``(M, N, out_last)``.
    Its contents are overwritten by the next forward pass of that size."""

    def __init__(self, layers: LayerStack, batch: int):
        w0 = layers.weights[0]
        members = w0.shape[0]
        self.batch = batch
        self.hidden = [torch.empty((batch, w.shape[2]), dtype=w.dtype, device=w.device) for w in layers.weights[:-1]]
        self.output = torch.empty((members, batch, layers.weights[-1].shape[2]), dtype=w0.dtype, device=w0.device)


@runtime_checkable
class FusedEnsemble(StepDynamics, Protocol):
    """An MLP ensemble that exposes its fast path to planners.

    Attributes:
        members: M.
        output_mean, output_std: ``(6,)`` the target normalisation (physical = normalised * std + mean).
    """

    members: int
    output_mean: torch.Tensor
    output_std: torch.Tensor

    def folded_layers(self, dtype: torch.dtype | None = None) -> LayerStack:
        """The layers for inputs in physical units (:meth:`LayerStack.take`): the input normalisation folded into
        the first layer, or, in a low-precision ``dtype``, applied before it."""
        ...

    def input_bounds(self) -> tuple[torch.Tensor, torch.Tensor]:
        """``(low, high)`` ``(12,)``: physical inputs are clamped to these (the training clip)."""
        ...

    def forward_layers(self, h: torch.Tensor, layers: LayerStack, per_member: bool,
                       workspace: LayerWorkspace | None = None) -> torch.Tensor:
        """The one forward pass: ``h (N, in)`` (or ``(M, N, in)``) through ``layers`` -> raw ``(M, N, 2 out)``;
        with a ``workspace`` (per-member form only) into its buffers, the result being ``workspace.output``."""
        ...

    def split_output(self, raw: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Raw output -> normalised mean and soft-bounded log-variance ``(M, N, out)``."""
        ...


def model_device(model) -> torch.device:
    """The device a model's tensors live on (cpu for models without any)."""
    for attr in ("input_mean", "output_mean"):
        t = getattr(model, attr, None)
        if isinstance(t, torch.Tensor):
            return t.device
    params = getattr(model, "parameters", None)
    if callable(params):
        for p in params():
            return p.device
    return torch.device("cpu")
