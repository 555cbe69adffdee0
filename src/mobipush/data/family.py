"""A family folder: one dataset per object (``mobipush.collection.family`` writes them)."""

from __future__ import annotations

import json
from pathlib import Path

FAMILY_FILE = "family.json"


def family_datasets(directory: str | Path) -> list[Path]:
    """The dataset folders of a family folder (in object order), or ``[directory]`` for a plain dataset."""
    directory = Path(directory)
    if (directory / FAMILY_FILE).is_file():
        specs = json.loads((directory / FAMILY_FILE).read_text())["objects"]
        return [directory / f"object-{i:03d}" for i in range(len(specs))]
    return [directory]
