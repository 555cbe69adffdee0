"""Data collection in simulation (thesis section 3.3.1): any registered controller drives the robot, the
episode loop of :mod:`mobipush.core.episode` runs it, and every episode lands durably in the dataset format."""

from mobipush.collection.collect import (
    THESIS_EPISODES,
    CollectionConfig,
    PolicyError,
    check_output_folder,
    collect,
    collection_policy,
    episode_rows,
)

__all__ = [
    "THESIS_EPISODES", "CollectionConfig", "PolicyError", "check_output_folder", "collect", "collection_policy",
    "episode_rows",
]
