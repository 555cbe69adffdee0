"""Data: preprocessing (eq 3.16-3.17) and the dataset format (Parquet shards + manifest), for simulated and
real recordings alike. Collection in simulation lives in :mod:`mobipush.collection`."""

from mobipush.data.dataset import Dataset, DatasetError, Split, manifest_hash, split_episodes
from mobipush.data.preprocess import (
    ContactFilter,
    contact_mask,
    finite_difference_velocities,
    spike_mask,
    transitions,
    ukf_velocities,
)

__all__ = [
    "ContactFilter", "Dataset", "DatasetError", "Split", "contact_mask", "finite_difference_velocities",
    "manifest_hash", "spike_mask", "split_episodes", "transitions", "ukf_velocities",
]
