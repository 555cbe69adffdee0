"""The git commit of the code that runs: recorded with every result (episode records, SAC training pieces)."""

from __future__ import annotations

import subprocess
from pathlib import Path

import mobipush


def source_commit(path: str | Path | None = None) -> tuple[str | None, bool | None]:
    """The git commit of the checkout that holds ``path`` (default: this package's source) and whether its
    tracked files differ from that commit; ``(None, None)`` outside a git checkout (an installed wheel)."""
    where = Path(path) if path is not None else Path(mobipush.__file__).resolve().parent
    try:
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=where, capture_output=True, text=True, timeout=30)
        if head.returncode != 0:
            return None, None
        status = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "--", "."], cwd=where,
                                capture_output=True, text=True, timeout=30)
    except (OSError, subprocess.TimeoutExpired):
        return None, None
    return head.stdout.strip(), bool(status.stdout.strip())


def commit_record(short: bool = True) -> dict[str, str | bool | None]:
    """What a benchmark's record says of the code that made it: ``commit`` (the short or full hash) and ``git_dirty``
    (:func:`source_commit`: whether the package's tracked files differ from it)."""
    sha, dirty = source_commit()
    return {"commit": sha[:8] if short and sha else sha, "git_dirty": dirty}
