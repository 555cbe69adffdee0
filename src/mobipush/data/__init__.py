"""Data: collection policies, preprocessing (eq 3.16-3.17) and the dataset format."""

from mobipush.data.collect import THESIS_EPISODES, CollectionConfig, collect, run_episode
from mobipush.data.dataset import Dataset, DatasetError, Split, manifest_hash, split_episodes
from mobipush.data.policies import PolicyError, make_policy, register_controller
from mobipush.data.preprocess import (
    ContactFilter,
    contact_mask,
    finite_difference_velocities,
    spike_mask,
    transitions,
    ukf_velocities,
)

__all__ = [
    "THESIS_EPISODES", "CollectionConfig", "ContactFilter", "Dataset", "DatasetError", "PolicyError", "Split",
    "collect", "contact_mask", "finite_difference_velocities", "make_policy", "manifest_hash", "register_controller",
    "run_episode", "spike_mask", "split_episodes", "transitions", "ukf_velocities",
]
