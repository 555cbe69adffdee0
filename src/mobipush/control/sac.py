"""``SACPushing``: a Stable-Baselines3 SAC policy as a pushing controller (thesis section 4.2.2).

The policy was trained on ``mobipush/Push-v0`` (see :mod:`mobipush.envs.sac_training`). Here it acts on a
:class:`~mobipush.world.PushState` and a goal, like every other controller: it rebuilds the Table 4.1
observation, keeps the previous command and the start distance the observation needs, and turns the
acceleration action into a velocity command exactly as the environment does.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from mobipush.control.shell import ControllerShell, limits_record
from mobipush.core.state import CONTROL_PERIOD
from mobipush.errors import InputError
from mobipush.observation import acceleration_command, push_observation, velocity_command
from mobipush.spec.robot import LimitProfile

POLICY_FILE = "policy.zip"
POLICY_INFO_FILE = "policy.json"


def load_sac(path: str | Path, device: str = "cpu"):
    """Load an SB3 SAC model from a policy folder (``policy.zip``) or a ``.zip`` file.

    Raises:
        InputError: the file is missing or is not a SAC model.
    """
    from stable_baselines3 import SAC

    path = Path(path)
    file = path / POLICY_FILE if path.is_dir() else path
    if not file.is_file():
        raise InputError(f"SAC policy {file} does not exist")
    try:
        return SAC.load(file, device=device)
    except Exception as exc:  # SB3 raises many types on a corrupt zip
        raise InputError(f"SAC policy {file} cannot be loaded: {type(exc).__name__}: {exc}") from None


def policy_info(path: str | Path) -> dict:
    """The ``policy.json`` written next to a trained policy (training settings and results), or ``{}``."""
    file = Path(path) / POLICY_INFO_FILE
    if not file.is_file():
        return {}
    try:
        return json.loads(file.read_text())
    except json.JSONDecodeError as exc:
        raise InputError(f"{file} is not valid JSON: {exc}") from None


class SACPushing(ControllerShell):
    """A trained SAC pushing policy behind the controller interface (``reset()``, ``act(state, goal)``).

    Args:
        policy: a loaded SB3 ``SAC`` model, or a path for :func:`load_sac`.
        limits: ``"sim"``, ``"real"`` or a :class:`LimitProfile` (the env's bounds during training).
        action_type: ``"acceleration"`` (thesis) or ``"velocity"``; must match the training env.
        deterministic: act with the mean action (True) or sample from the policy.
        device: torch device for loading from a path.
    """

    def __init__(self, policy, limits: str | LimitProfile = "sim", action_type: str = "acceleration",
                 deterministic: bool = True, device: str = "cpu"):
        if action_type not in ("acceleration", "velocity"):
            raise InputError(f"action_type must be 'acceleration' or 'velocity', got {action_type!r}")
        self.policy = load_sac(policy, device) if isinstance(policy, str | Path) else policy
        shape = getattr(self.policy.observation_space, "shape", None)
        if shape != (16,):
            raise InputError(f"SAC policy observes shape {shape}, expected (16,) (Table 4.1)")
        super().__init__(limits)
        self.action_type = action_type
        self.deterministic = deterministic
        self._command = np.zeros(2)
        self._start_distance: float | None = None

    def settings(self) -> dict:
        return {"sac": {"limits": limits_record(self.limits_spec)}}

    def restart(self, seed: int | None = None) -> None:
        """Start a new episode: zero previous command, forget the start distance (with ``deterministic``
        actions the policy has no randomness, so ``seed`` changes nothing)."""
        self._command = np.zeros(2)
        self._start_distance = None

    def unusable_state(self) -> None:
        self._command = np.zeros(2)  # the robot is commanded zero: the observation's previous command follows

    def decide(self, state, robot: np.ndarray, obj: np.ndarray, goal: np.ndarray) -> np.ndarray:
        """The policy's action on the Table 4.1 observation, turned into a velocity command as the env does."""
        if self._start_distance is None:
            self._start_distance = float(math.hypot(*(goal - obj[0:2])))
        obs = push_observation(robot, obj, goal, self._command, self._start_distance)
        action, _ = self.policy.predict(obs, deterministic=self.deterministic)
        if self.action_type == "velocity":
            self._command = velocity_command(action, self.limits)
        else:
            self._command = acceleration_command(self._command, action, self.limits, CONTROL_PERIOD)
        return self._command.copy()
