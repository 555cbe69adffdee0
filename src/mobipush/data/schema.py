"""The dataset format: one Parquet shard per episode plus a JSON manifest.

A row is one 0.1 s step: the state observed at ``time`` and the command applied from then on. The
last row of an episode holds the final state; its command is zero and ``last`` is true. Real-robot
recordings fit the same schema (set ``touching`` and ``contact_gap`` from your own contact estimate,
or leave them at their defaults, and run the preprocessing of :mod:`mobipush.data.preprocess`).
"""

from __future__ import annotations

import pyarrow as pa

SCHEMA_VERSION = 1
MANIFEST_FILE = "manifest.json"
SHARD_DIR = "shards"

ROBOT_COLUMNS = ("robot_x", "robot_y", "robot_theta", "robot_v", "robot_omega")
OBJECT_COLUMNS = ("object_x", "object_y", "object_theta", "object_vx", "object_vy", "object_omega")
COMMAND_COLUMNS = ("command_v", "command_omega")

SCHEMA = pa.schema(
    [
        pa.field("episode", pa.int32(), nullable=False),
        pa.field("step", pa.int32(), nullable=False),
        pa.field("time", pa.float64(), nullable=False),
        *(pa.field(c, pa.float64(), nullable=False) for c in ROBOT_COLUMNS),
        *(pa.field(c, pa.float64(), nullable=False) for c in OBJECT_COLUMNS),
        *(pa.field(c, pa.float64(), nullable=False) for c in COMMAND_COLUMNS),
        pa.field("in_contact", pa.bool_(), nullable=False),
        pa.field("touching", pa.bool_(), nullable=False),
        pa.field("contact_gap", pa.float64(), nullable=False),
        pa.field("contact_angle", pa.float64(), nullable=False),
        pa.field("friction", pa.float64(), nullable=False),
        pa.field("last", pa.bool_(), nullable=False),
    ],
    metadata={"mobipush_schema_version": str(SCHEMA_VERSION)},
)

UNITS = {
    "time": "s",
    "robot_x": "m", "robot_y": "m", "robot_theta": "rad", "robot_v": "m/s", "robot_omega": "rad/s",
    "object_x": "m", "object_y": "m", "object_theta": "rad", "object_vx": "m/s", "object_vy": "m/s",
    "object_omega": "rad/s", "command_v": "m/s", "command_omega": "rad/s", "contact_gap": "m",
    "contact_angle": "rad", "friction": "1",
}

FRAMES = {
    "robot_*, object_*": "world frame W; object velocities in W (design.md section 1)",
    "robot_v, command_v": "forward speed along the robot heading",
    "contact_angle": "robot frame R, angle of the bumper point nearest the object",
}


def shard_name(episode: int) -> str:
    """File name of an episode's shard inside ``SHARD_DIR``."""
    return f"episode-{episode:06d}.parquet"
