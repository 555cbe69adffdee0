"""Training pairs from a dataset: object-frame inputs (eq 3.9-3.12) and state-change targets (eq 3.13-3.15)."""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import numpy as np
import torch

from mobipush.data.preprocess import ContactFilter, contact_mask, spike_mask, transitions
from mobipush.geometry import object_delta_to_object_frame, wrap_angle
from mobipush.models.interface import model_input
from mobipush.spec.robot import RobotGeometry

if TYPE_CHECKING:  # the dataset format (pyarrow) is only this module's callers'
    from mobipush.data.dataset import Dataset

INPUT_NAMES = ("rel_x", "rel_y", "rel_theta", "rel_vx", "rel_vy", "rel_omega", "obj_vx", "obj_vy", "obj_omega",
               "cmd_vx", "cmd_vy", "cmd_omega")
TARGET_NAMES = ("dx", "dy", "dtheta", "dvx", "dvy", "domega")


class Transitions(NamedTuple):
    """Consecutive-row pairs that passed preprocessing.

    Attributes:
        inputs: ``(N, 12)`` eq 3.9 in the object frame at t.
        targets: ``(N, 6)`` object-state change t -> t+1 in the object frame at t (inverse of eq 3.14).
        episode: ``(N,)`` episode ids; step: ``(N,)`` step index of t.
        robot, obj, command: ``(N, 5)``, ``(N, 6)``, ``(N, 2)`` the raw state at t (for rollouts).
        next_obj: ``(N, 6)`` the object state at t+1.
    """

    inputs: np.ndarray
    targets: np.ndarray
    episode: np.ndarray
    step: np.ndarray
    robot: np.ndarray
    obj: np.ndarray
    command: np.ndarray
    next_obj: np.ndarray

    def __len__(self) -> int:
        return len(self.inputs)

    def subset(self, mask: np.ndarray) -> Transitions:
        return Transitions(*(a[mask] for a in self))


def model_inputs(robot: np.ndarray, obj: np.ndarray, command: np.ndarray) -> np.ndarray:
    """Eq 3.9 for numpy arrays ``(N, 5), (N, 6), (N, 2) -> (N, 12)``."""
    return model_input(torch.as_tensor(robot), torch.as_tensor(obj), torch.as_tensor(command)).numpy()


def object_targets(obj: np.ndarray, next_obj: np.ndarray) -> np.ndarray:
    """State change in the object frame at t, ``(N, 6)``, with the angle change wrapped."""
    delta = next_obj - obj
    delta[:, 2] = wrap_angle(delta[:, 2])
    return object_delta_to_object_frame(delta, obj[:, 2])


def default_contact_filter(manifest: dict, epsilon: float = 0.08) -> ContactFilter:
    """Eq 3.16-3.17 with the object and robot of a dataset's manifest."""
    obj = manifest["object"]
    geometry = RobotGeometry.from_record(manifest.get("robot", {}))
    half_depth = obj["width"] / 2 if obj["kind"] == "box" else obj["radius"]
    return ContactFilter(contact_distance=geometry.bumper_reach + half_depth, bumper_width=geometry.bumper_width,
                         epsilon=epsilon)


def load_transitions(dataset: Dataset, episodes=None, contact: ContactFilter | None = None) -> Transitions:
    """All preprocessed transitions of ``episodes`` (default: every episode) of a dataset."""
    arrays = dataset.arrays(episodes)
    robot, obj, command = arrays["robot"], arrays["object"], arrays["command"]
    keep = contact_mask(robot, obj, contact or default_contact_filter(dataset.manifest)) & spike_mask(robot, obj)
    cur, nxt = transitions(arrays["episode"], arrays["step"], keep)  # a last row is never a "current" row
    return Transitions(
        inputs=model_inputs(robot[cur], obj[cur], command[cur]),
        targets=object_targets(obj[cur], obj[nxt]),
        episode=arrays["episode"][cur], step=arrays["step"][cur],
        robot=robot[cur], obj=obj[cur], command=command[cur], next_obj=obj[nxt],
    )
