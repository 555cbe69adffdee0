"""Where a result came from: the code, the libraries and the thread count that made it.

Every episode record of a suite carries a provenance (:func:`current_provenance`), measured in the process
that ran the episode. Two records with different provenance (another commit, torch version or thread count)
may differ for that reason alone (an MPPI episode's outcome depends on torch's thread count), so a table is
made only of records of one provenance (:func:`common_provenance`).
"""

from __future__ import annotations

import platform

import mujoco
import numpy as np
import torch

import mobipush
from mobipush.core.cpu import cpu_info, isa_family
from mobipush.core.source import source_commit
from mobipush.errors import InputError

PROVENANCE_FIELDS = ("mobipush", "git_commit", "git_dirty", "python", "torch", "torch_threads", "numpy", "mujoco")
"""The fields every provenance has; all of them must agree between the records of one table."""
LATER_FIELDS = ("cpu_family",)
"""Fields recorded since a later version (:func:`mobipush.core.cpu.isa_family`: records of two instruction-set
families differ in their last digits); they must agree where both records have them."""
INFO_FIELDS = ("cpu_model",)
"""Fields that say more of the machine but never keep two records apart (two CPUs of one family compute alike)."""


def current_provenance(commit: tuple[str | None, bool | None] | None = None) -> dict:
    """This process's provenance (:data:`PROVENANCE_FIELDS`); ``commit`` as :func:`source_commit` gives it
    (looked up when None)."""
    sha, dirty = commit if commit is not None else source_commit()
    return {"mobipush": mobipush.__version__, "git_commit": sha, "git_dirty": dirty,
            "python": platform.python_version(), "torch": torch.__version__,
            "torch_threads": torch.get_num_threads(), "numpy": np.__version__, "mujoco": mujoco.__version__,
            "cpu_family": isa_family(), "cpu_model": cpu_info().model}


def provenance_clash(a: dict, b: dict) -> list[str]:
    """The provenance fields on which ``a`` and ``b`` differ (:data:`LATER_FIELDS` only where both have them)."""
    return [name for name in PROVENANCE_FIELDS if a.get(name) != b.get(name)] + [
        name for name in LATER_FIELDS if name in a and name in b and a[name] != b[name]]


def common_provenance(records: list[dict], where: str) -> dict | None:
    """The one provenance of ``records``; None when none of them has one (records from before provenance
    was kept).

    Raises:
        InputError: the records mix provenances, or some have one and some not (``where`` names them).
    """
    with_it = [r for r in records if "provenance" in r]
    if not with_it:
        return None
    if len(with_it) < len(records):
        raise InputError(f"{where}: {len(records) - len(with_it)} of {len(records)} episode records have no "
                         f"provenance; rerun them (delete their files) so one table holds one provenance")
    first = with_it[0]["provenance"]
    for record in with_it[1:]:
        clash = provenance_clash(first, record["provenance"])
        if clash:
            detail = ", ".join(f"{n} {first.get(n)!r} and {record['provenance'].get(n)!r}" for n in clash[:3])
            raise InputError(f"{where}: the episode records mix provenances ({detail}); rerun them in one "
                             f"checkout, or use another --out")
    return first


def describe_provenance(provenance: dict | None) -> str:
    """One line for a report: the commit, the versions and the thread count (or that none was recorded)."""
    if provenance is None:
        return "Not recorded (these episodes are from before records kept their provenance)."
    commit = provenance.get("git_commit")
    where = "no git checkout" if commit is None else f"commit `{commit[:12]}`" + (
        " with local changes" if provenance.get("git_dirty") else "")
    cpu = f", a CPU of the {provenance['cpu_family']} family" if provenance.get("cpu_family") else ""
    if provenance.get("cpu_model"):
        cpu += f" ({provenance['cpu_model']})"
    return (f"{where}; mobipush {provenance.get('mobipush')}, Python {provenance.get('python')}, torch "
            f"{provenance.get('torch')} on {provenance.get('torch_threads')} thread(s), NumPy "
            f"{provenance.get('numpy')}, MuJoCo {provenance.get('mujoco')}{cpu}.")
