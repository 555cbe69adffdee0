"""Faults of a real lab (design.md section 8): typed settings, the sensing channel and the delayed plant.

The physical faults (``mass``, ``friction``, ``friction_patch``, ``shove``) act in the simulated world
(:class:`mobipush.world.World` reads them from its :class:`~mobipush.world.Scenario`); the sensing and timing
faults act between the plant and the controller (:func:`fault_layers`).
"""

from __future__ import annotations

from mobipush.faults.config import FAULT_KEYS, NO_FAULTS, FaultConfig, FaultError
from mobipush.faults.sensing import DelayedPlant, SensorChannel, dropout_start_probability


def fault_layers(plant, faults: FaultConfig | None, seed: int):
    """``(plant, sensor)`` for an episode under ``faults``: the plant behind a :class:`DelayedPlant` when there
    is latency, and a :class:`SensorChannel` (None without sensing faults) for the episode loop's ``sensor``."""
    if faults is None or not faults.senses:
        return plant, None
    if faults.latency:
        plant = DelayedPlant(plant, faults.latency)
    return plant, SensorChannel(faults, seed, plant.control_dt)


__all__ = ["FAULT_KEYS", "NO_FAULTS", "DelayedPlant", "FaultConfig", "FaultError", "SensorChannel",
           "dropout_start_probability", "fault_layers"]
