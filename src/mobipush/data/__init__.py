"""Data: preprocessing (eq 3.16-3.17) and the dataset format (Parquet shards + manifest), for simulated and
real recordings alike. Collection in simulation lives in :mod:`mobipush.collection`.

The names below load their module on first use (PEP 562): preprocessing alone does not import pyarrow.
"""

import importlib

_WHERE = {
    "Dataset": "dataset", "DatasetError": "dataset", "Split": "dataset", "manifest_hash": "dataset",
    "split_episodes": "dataset", "ContactFilter": "preprocess", "contact_mask": "preprocess",
    "finite_difference_velocities": "preprocess", "spike_mask": "preprocess", "transitions": "preprocess",
    "ukf_velocities": "preprocess",
}


def __getattr__(name: str):
    if name in _WHERE:
        return getattr(importlib.import_module(f"mobipush.data.{_WHERE[name]}"), name)
    raise AttributeError(f"module 'mobipush.data' has no attribute {name!r}")


__all__ = sorted(_WHERE)
