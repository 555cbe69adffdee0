"""Data from many objects, for one model of them all (:mod:`mobipush.models.context`).

A *family* folder holds one ordinary dataset per random object (:func:`mobipush.spec.objects.random_object_spec`)
and ``family.json`` listing them::

    DIR/family.json             {"objects": [spec, ...], "episodes": M, "seed": S, "policy": ...}
    DIR/object-000/ ...         a dataset (manifest.json, shards/) of object 0
    ...

Object ``i`` is drawn from ``(seed, i)`` and collected with collection seed ``seed * 1000 + i``, so a family is
fixed by its seed and size, a rerun continues an interrupted one, and a bigger family keeps the smaller one's
objects.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mobipush.collection.collect import CollectionConfig, collect
from mobipush.core.io import atomic_write_bytes
from mobipush.data.family import FAMILY_FILE
from mobipush.errors import InputError
from mobipush.spec.objects import random_object_spec


@dataclass(frozen=True)
class FamilyConfig:
    """What to collect: ``objects`` random objects, ``episodes`` each, with ``policy`` (collection policies)."""

    objects: int = 40
    episodes: int = 30
    seed: int = 0
    policy: str = "navigation"
    limits: str = "sim"
    cylinder_fraction: float = 0.3

    def __post_init__(self) -> None:
        for name in ("objects", "episodes"):
            if not (isinstance(getattr(self, name), int) and getattr(self, name) >= 1):
                raise InputError(f"family {name}={getattr(self, name)!r} must be a positive integer")
        if not 0.0 <= self.cylinder_fraction <= 1.0:
            raise InputError(f"family cylinder_fraction={self.cylinder_fraction} must be in [0, 1]")

    def object_spec(self, index: int) -> str:
        return random_object_spec(np.random.default_rng([self.seed, index]), self.cylinder_fraction)


def collect_family(config: FamilyConfig, out: str | Path, workers: int | None = None,
                   progress: Callable[[int, int], None] | None = None) -> dict:
    """Collect (or continue) a family into ``out``; returns ``family.json``'s content."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    specs = [config.object_spec(i) for i in range(config.objects)]
    family = {"objects": specs, "episodes": config.episodes, "seed": config.seed, "policy": config.policy,
              "limits": config.limits, "cylinder_fraction": config.cylinder_fraction}
    file = out / FAMILY_FILE
    if file.is_file():
        old = json.loads(file.read_text())
        same_settings = all(old.get(k) == v for k, v in family.items() if k != "objects")
        if not same_settings or old["objects"] != specs[:len(old["objects"])]:
            raise InputError(f"{out} holds a family collected with other settings; use another --out")
    atomic_write_bytes(file, json.dumps(family, indent=2).encode())
    total = config.objects * config.episodes
    for i, spec in enumerate(specs):
        collection = CollectionConfig(episodes=config.episodes, seed=config.seed * 1000 + i, obj=spec,
                                      policy=config.policy, limits=config.limits)
        collect(collection, out / f"object-{i:03d}", workers=workers, resume=True,
                progress=(lambda done, _total, i=i: progress(i * config.episodes + done, total)) if progress else None)
    return family
