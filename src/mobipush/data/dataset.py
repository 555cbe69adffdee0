"""Reading, writing and splitting datasets (format in :mod:`mobipush.data.schema`)."""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from mobipush import __version__
from mobipush.core.io import atomic_write_bytes
from mobipush.core.state import CONTROL_PERIOD
from mobipush.data.schema import (
    COMMAND_COLUMNS,
    FRAMES,
    MANIFEST_FILE,
    OBJECT_COLUMNS,
    ROBOT_COLUMNS,
    SCHEMA,
    SCHEMA_VERSION,
    SHARD_DIR,
    UNITS,
    shard_name,
)
from mobipush.errors import InputError


class DatasetError(InputError):
    """A missing, truncated or mismatched dataset file; the message names it."""


def file_sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def episode_table(episode: int, rows: dict[str, np.ndarray]) -> pa.Table:
    """Build a schema-conforming table for one episode from column arrays (``episode`` is filled in)."""
    n = len(rows["step"])
    arrays = []
    for field in SCHEMA:
        if field.name == "episode":
            arrays.append(pa.array(np.full(n, episode, dtype=np.int32), type=field.type))
        else:
            arrays.append(pa.array(np.asarray(rows[field.name]), type=field.type))
    return pa.Table.from_arrays(arrays, schema=SCHEMA)


def append_row(rows: dict[str, list], state, command, last: bool, step: int | None = None) -> None:
    """Append one schema row to ``rows`` (column lists): ``state`` (a :class:`~mobipush.core.PushState`) and the
    ``command (2,)`` applied from then on. ``step`` is the control period's index (default: the rows already
    there); a recording with gaps numbers its periods so that no transition spans a gap."""
    values = {
        "step": len(rows.get("step", ())) if step is None else int(step), "time": state.time,
        **dict(zip(ROBOT_COLUMNS, (float(v) for v in state.robot), strict=True)),
        **dict(zip(OBJECT_COLUMNS, (float(v) for v in state.object), strict=True)),
        "command_v": float(command[0]), "command_omega": float(command[1]), "in_contact": state.in_contact,
        "touching": state.touching, "contact_gap": state.contact_gap, "contact_angle": state.contact_angle,
        "friction": state.friction, "last": last,
    }
    for key, value in values.items():
        rows.setdefault(key, []).append(value)


def write_episode(directory: Path, episode: int, table: pa.Table) -> Path:
    """Write one episode's shard durably into ``directory/shards``."""
    shards = directory / SHARD_DIR
    shards.mkdir(parents=True, exist_ok=True)
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink, compression="zstd", write_statistics=False)
    path = shards / shard_name(episode)
    atomic_write_bytes(path, sink.getvalue().to_pybytes())
    return path


def write_manifest(directory: Path, manifest: dict) -> None:
    atomic_write_bytes(directory / MANIFEST_FILE, (json.dumps(manifest, indent=2, sort_keys=True) + "\n").encode())


def shard_entries(directory: str | Path) -> list[dict]:
    """The manifest entries ``{episode, file, rows, sha256}`` of every readable shard in ``directory/shards``,
    by episode id (a writer that appends episodes one at a time rebuilds its manifest from these)."""
    entries = []
    shards = Path(directory) / SHARD_DIR
    for path in sorted(shards.glob("episode-*.parquet")) if shards.is_dir() else ():
        episode = int(path.stem.split("-")[1])
        entries.append({"episode": episode, "file": path.name, "rows": read_shard(path).num_rows,
                        "sha256": file_sha256(path)})
    return entries


def appended_manifest(directory: str | Path, obj: dict, robot: dict, limits: dict, source: str, policy: str,
                      **extra) -> dict:
    """The manifest of a dataset that grows episode by episode (a robot's recorder, a bag import): every readable
    shard in ``directory/shards``, the object, robot and limit settings as dicts, and ``extra`` fields."""

    shards = shard_entries(directory)
    return {
        "format": "mobipush-dataset", "schema_version": SCHEMA_VERSION, "columns": SCHEMA.names, "units": UNITS,
        "frames": FRAMES, "control_period": CONTROL_PERIOD, "object": obj, "robot": robot, "limits": limits,
        "source": source, "policy": policy, "episodes": len(shards), "samples": int(sum(s["rows"] for s in shards)),
        "complete": True, "shards": shards, **extra, "mobipush_version": __version__,
    }


def merge_datasets(sources: list[str | Path], out: str | Path, **extra) -> dict:
    """Copy the episodes of several datasets of one object, robot and limits into ``out``, numbered on from 0 in
    the order given, and write its manifest: ``parts`` lists each source with its first and last new episode id
    and its own manifest's policy, seed and SHA-256; ``extra`` fields are added. Episodes already in ``out`` are
    rewritten (the merge is idempotent).

    Raises:
        DatasetError: a source does not open, or the sources disagree on the object, robot or limits.
    """
    out = Path(out)
    opened = [Dataset.open(source) for source in sources]
    if not opened:
        raise DatasetError("merge_datasets needs at least one source dataset")
    first = opened[0].manifest
    for data in opened[1:]:
        for key in ("object", "robot", "limits"):
            if data.manifest.get(key) != first.get(key):
                raise DatasetError(f"cannot merge {data.directory} into {out}: its {key} differs from "
                                   f"{opened[0].directory}'s")
    parts, next_id = [], 0
    for data in opened:
        start = next_id
        table = data.table()
        ids = table.column("episode").to_numpy()
        for episode in data.episodes:
            rows = table.filter(pa.array(ids == episode))
            column = SCHEMA.field("episode")
            renumbered = rows.set_column(rows.schema.get_field_index("episode"), column,
                                         pa.array(np.full(rows.num_rows, next_id), type=column.type))
            write_episode(out, next_id, renumbered)
            next_id += 1
        parts.append({"source": str(data.directory), "episodes": [start, next_id - 1],
                      "policy": data.manifest.get("policy"), "seed": data.manifest.get("seed"),
                      "manifest_sha256": manifest_hash(data.directory)})
    for stale in sorted((out / SHARD_DIR).glob("episode-*.parquet")):
        if int(stale.stem.split("-")[1]) >= next_id:
            stale.unlink()
    manifest = appended_manifest(out, first["object"], first["robot"], first["limits"],
                                 first.get("source", "simulation"), "mixed", parts=parts, **extra)
    write_manifest(out, manifest)
    return manifest


def read_manifest(directory: str | Path) -> dict:
    """The dataset's manifest, validated."""
    path = Path(directory) / MANIFEST_FILE
    if not path.is_file():
        raise DatasetError(f"dataset {directory}: {MANIFEST_FILE} is missing")
    try:
        manifest = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise DatasetError(f"dataset manifest {path} is not valid JSON: {err}") from None
    if not isinstance(manifest, dict) or manifest.get("format") != "mobipush-dataset":
        raise DatasetError(f"{path} is not a mobipush dataset manifest")
    if manifest.get("schema_version") != SCHEMA_VERSION:
        raise DatasetError(f"{path}: schema version {manifest.get('schema_version')}, expected {SCHEMA_VERSION}")
    if manifest.get("columns") != SCHEMA.names:
        raise DatasetError(f"{path}: columns do not match schema version {SCHEMA_VERSION}")
    for key in ("episodes", "shards"):
        if key not in manifest:
            raise DatasetError(f"{path}: manifest has no {key!r}")
    return manifest


def manifest_hash(directory: str | Path) -> str:
    """SHA-256 of the manifest file: identifies the data a model was trained on."""
    return file_sha256(Path(directory) / MANIFEST_FILE)


def read_shard(path: Path, expected_sha256: str | None = None, expected_rows: int | None = None) -> pa.Table:
    """Read and validate one episode shard."""
    if not path.is_file():
        raise DatasetError(f"dataset shard {path} is missing")
    if expected_sha256 is not None and file_sha256(path) != expected_sha256:
        raise DatasetError(f"dataset shard {path} does not match the manifest's hash (truncated or modified)")
    try:
        table = pq.read_table(path)
    except (pa.ArrowInvalid, OSError) as err:
        raise DatasetError(f"dataset shard {path} cannot be read: {err}") from None
    if table.schema.remove_metadata() != SCHEMA.remove_metadata():
        raise DatasetError(f"dataset shard {path} has columns {table.schema.names}, expected {SCHEMA.names}")
    if expected_rows is not None and table.num_rows != expected_rows:
        raise DatasetError(f"dataset shard {path} has {table.num_rows} rows, manifest says {expected_rows}")
    return table


@dataclass(frozen=True)
class Split:
    """Episode ids of the train, validation and test splits."""

    train: tuple[int, ...]
    validation: tuple[int, ...]
    test: tuple[int, ...]


def split_episodes(episodes, seed: int = 0, fractions: tuple[float, float, float] = (0.7, 0.1, 0.2)) -> Split:
    """Split episode ids 70/10/20 (section 3.4) by a seeded permutation; no episode in two splits."""
    ids = np.array(sorted(int(e) for e in episodes))
    if not np.isclose(sum(fractions), 1.0) or min(fractions) < 0:
        raise InputError(f"split fractions {fractions} must be non-negative and sum to 1")
    perm = np.random.default_rng(seed).permutation(ids)
    n_train = int(round(fractions[0] * len(ids)))
    n_val = int(round(fractions[1] * len(ids)))
    return Split(tuple(sorted(perm[:n_train].tolist())), tuple(sorted(perm[n_train:n_train + n_val].tolist())),
                 tuple(sorted(perm[n_train + n_val:].tolist())))


class Dataset:
    """A validated dataset folder.

    Example::

        data = Dataset.open("assets/datasets/box-sim")
        table = data.table()                    # all rows, a pyarrow Table
        split = data.split(seed=0)              # episode ids, 70/10/20
    """

    def __init__(self, directory: Path, manifest: dict, table: pa.Table):
        self.directory = directory
        self.manifest = manifest
        self._table = table

    @classmethod
    def open(cls, directory: str | Path) -> Dataset:
        """Open and validate a dataset: manifest, every shard's hash, schema and row count."""
        directory = Path(directory)
        if not directory.is_dir():
            raise DatasetError(f"dataset folder {directory} does not exist")
        manifest = read_manifest(directory)
        tables = []
        for entry in manifest["shards"]:
            path = directory / SHARD_DIR / entry["file"]
            tables.append(read_shard(path, entry["sha256"], entry["rows"]))
        if not tables:
            raise DatasetError(f"dataset {directory} has no episodes")
        return cls(directory, manifest, pa.concat_tables(tables))

    def table(self) -> pa.Table:
        return self._table

    @property
    def episodes(self) -> list[int]:
        return sorted(int(e["episode"]) for e in self.manifest["shards"])

    @property
    def num_rows(self) -> int:
        return self._table.num_rows

    def split(self, seed: int = 0) -> Split:
        return split_episodes(self.episodes, seed)

    def arrays(self, episodes=None) -> dict[str, np.ndarray]:
        """Column arrays, optionally restricted to some episode ids: ``robot (N, 5)``, ``object (N, 6)``,
        ``command (N, 2)`` plus every scalar column by name."""
        table = self._table
        if episodes is not None:
            mask = np.isin(table.column("episode").to_numpy(), np.asarray(list(episodes)))
            table = table.filter(pa.array(mask))
        out = {name: table.column(name).to_numpy() for name in table.column_names}
        out["robot"] = np.stack([out[c] for c in ROBOT_COLUMNS], axis=1)
        out["object"] = np.stack([out[c] for c in OBJECT_COLUMNS], axis=1)
        out["command"] = np.stack([out[c] for c in COMMAND_COLUMNS], axis=1)
        return out
