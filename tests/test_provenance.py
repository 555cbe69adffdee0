"""Every suite record carries where it came from, and a table never mixes two origins."""

import json
import subprocess
from pathlib import Path

import pytest
import torch

from mobipush.core.io import folder_digest
from mobipush.errors import InputError
from mobipush.experiments import SuiteConfig, run_suite
from mobipush.experiments.provenance import (
    INFO_FIELDS,
    LATER_FIELDS,
    PROVENANCE_FIELDS,
    common_provenance,
    describe_provenance,
    provenance_clash,
    source_commit,
)
from mobipush.experiments.report import write_report

REPO = Path(__file__).resolve().parents[1]
SUITE = SuiteConfig(name="prov", goals=((3.0, 0.0),), seeds=2, controllers=("adaptive",), first_seed=1000)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("prov")
    threads = torch.get_num_threads()
    torch.set_num_threads(2)  # the runner pins one thread per episode, whatever the caller uses
    try:
        records = run_suite(SUITE, out, workers=1)
    finally:
        torch.set_num_threads(threads)
    return out, records


def _rewrite(out: Path, change) -> None:
    for file in sorted((out / "episodes").glob("*.json"))[:1]:
        record = json.loads(file.read_text())
        change(record)
        file.write_text(json.dumps(record))


def test_every_record_carries_its_provenance(run):
    out, records = run
    for record in records:
        provenance = record["provenance"]
        assert set(provenance) == set(PROVENANCE_FIELDS) | set(LATER_FIELDS) | set(INFO_FIELDS)
        assert provenance["cpu_model"] and provenance["cpu_family"] in ("amx", "avx512", "avx2", "baseline")
        assert provenance["torch_threads"] == 1 and provenance["torch"] == torch.__version__
    head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=REPO, capture_output=True, text=True)
    if head.returncode == 0:  # a checkout (CI clones one): the record names its commit
        assert records[0]["provenance"]["git_commit"] == head.stdout.strip() == source_commit()[0]


def test_the_report_names_the_provenance_and_refuses_a_mix(run, tmp_path):
    out, records = run
    (tmp_path / "ok").mkdir()
    summary = write_report("prov", records, tmp_path / "ok")
    assert summary["provenance"] == records[0]["provenance"]
    assert "## Provenance" in (tmp_path / "ok" / "summary.md").read_text()
    other = [records[0], {**records[1], "provenance": {**records[1]["provenance"], "git_commit": "0" * 40}}]
    (tmp_path / "mixed").mkdir()
    with pytest.raises(InputError, match="mix provenances.*git_commit"):
        write_report("prov", other, tmp_path / "mixed")
    assert not any((tmp_path / "mixed").iterdir())  # nothing half-written
    legacy = [records[0], {k: v for k, v in records[1].items() if k != "provenance"}]
    with pytest.raises(InputError, match="1 of 2 episode records have no provenance"):
        common_provenance(legacy, "here")
    assert common_provenance([{k: v for k, v in r.items() if k != "provenance"} for r in records], "x") is None


def test_resuming_refuses_episodes_of_another_provenance(run, tmp_path):
    out, records = run
    copy = tmp_path / "copy"
    (copy / "episodes").mkdir(parents=True)
    for file in (out / "episodes").glob("*.json"):
        (copy / "episodes" / file.name).write_bytes(file.read_bytes())
    (copy / "suite.json").write_bytes((out / "suite.json").read_bytes())
    assert len(run_suite(SUITE, copy)) == 2  # same checkout: resumes without running anything
    _rewrite(copy, lambda r: r["provenance"].update(torch="1.0.0"))
    with pytest.raises(InputError, match="mix provenances"):
        run_suite(SUITE, copy)
    _rewrite(copy, lambda r: r["provenance"].update(torch=torch.__version__, torch_threads=2))
    for file in (copy / "episodes").glob("*.json"):  # all of them from a two-thread run
        record = json.loads(file.read_text())
        record["provenance"]["torch_threads"] = 2
        file.write_text(json.dumps(record))
    with pytest.raises(InputError, match="another provenance.*torch_threads 2 now 1"):
        run_suite(SUITE, copy)
    for file in (copy / "episodes").glob("*.json"):
        record = json.loads(file.read_text())
        del record["provenance"]
        file.write_text(json.dumps(record))
    with pytest.raises(InputError, match="2 episode\\(s\\) without provenance"):
        run_suite(SUITE, copy)


def test_provenance_helpers_by_hand(tmp_path):
    a = {name: 1 for name in PROVENANCE_FIELDS}
    assert provenance_clash(a, dict(a)) == [] and provenance_clash(a, {**a, "numpy": 2, "mujoco": 3}) == ["numpy", "mujoco"]
    # the CPU family, recorded since a later version: compared where both records have it
    assert provenance_clash({**a, "cpu_family": "avx2"}, {**a, "cpu_family": "amx"}) == ["cpu_family"]
    assert provenance_clash({**a, "cpu_family": "avx2"}, a) == []
    line = describe_provenance({"git_commit": "abcdef1234567890", "git_dirty": True, "mobipush": "0.1.0",
                                "python": "3.11.2", "torch": "2.13.0", "torch_threads": 1, "numpy": "2.0",
                                "mujoco": "3.3"})
    assert line.startswith("commit `abcdef123456` with local changes;") and "torch 2.13.0 on 1 thread(s)" in line
    assert describe_provenance(None).startswith("Not recorded")
    assert source_commit(tmp_path) == (None, None)  # not a git checkout
    (tmp_path / "m").mkdir()
    (tmp_path / "m" / "w.bin").write_bytes(b"\x00\x01")
    before = folder_digest(tmp_path / "m")
    (tmp_path / "m" / "w.bin").write_bytes(b"\x00\x02")
    assert folder_digest(tmp_path / "m") != before


def test_mppi_settings_name_the_models_digest():
    from mobipush.core.assets import DEFAULT_MODEL, asset_path
    from mobipush.registry import controller_settings

    assert controller_settings("mppi")["model_sha256"] == folder_digest(asset_path(DEFAULT_MODEL))


AWAITING_RERUN: tuple[str, ...] = ()
"""Committed result folders from before records kept their provenance and the stop rule was shared; each is to be
rerun (and taken off this list). A folder not listed must have a provenance in every record."""


def test_committed_records_carry_their_provenance_unless_awaiting_a_rerun():
    results = REPO / "results"
    files = sorted(results.glob("**/episodes/*.json"))
    assert files, "no committed episode records found"
    missing, stale = [], set()
    for file in files:
        top = file.relative_to(results).parts[0]
        record = json.loads(file.read_text())
        if top in AWAITING_RERUN:
            if "provenance" not in record:
                stale.add(top)
            continue
        if not set(PROVENANCE_FIELDS) <= set(record.get("provenance", {})) or "protocol" not in record:
            missing.append(str(file.relative_to(REPO)))
    assert not missing, f"{len(missing)} committed records lack provenance or protocol, e.g. {missing[:3]}"
    rerun = set(AWAITING_RERUN) - stale
    assert not rerun, f"rerun with provenance: take {sorted(rerun)} off AWAITING_RERUN"
    for folder in ("free", "obstacles"):  # the tables of the README's Results section
        assert any(f.relative_to(results).parts[0] == folder for f in files)


INPUT_FILES = ("suite.json", "config.json")
"""Files under results/ that are inputs, not records: a suite's definition, a model's architecture."""
AWAITING_PROVENANCE: dict[str, str] = {
    "results/adaptive-search/": "the 80-trial search of the adaptive controller (~2 h), from before provenance",
    "results/demo/amx/": "the demo on the earlier AMX machine, before the demo wrote its provenance (not here to rerun)",
    "results/demo/avx2/": "the cross-CPU demo of an old commit, before the demo wrote its provenance",
    "results/faults/": "the hardening summary: a commit without the dirty flag (the sweep's summary has its own now)",
    "results/learning/": "mobipush learn's files (curve, learn, rounds): from before provenance (45 min a run)",
    "results/model-comparison/": "Appendix A's model metrics, from before provenance",
    "results/robots/": "the learning runs (curve, learn, rounds): from before provenance (the suite has its own)",
    "results/ros/": "ROS 1 records: latency and watchdog without the dirty flag, the lab model's metrics; the "
                    "first lab pushes and fidelity pairs (before-shared-stop/)",
    "results/ros2/": "ROS 2 records: latency without the dirty flag, the lab model's metrics; the first lab "
                     "pushes and fidelity pairs (before-provenance/)",
    "results/sac/": "SAC policy and search records, from before provenance (hours of training)",
    "results/speed/large-k/": "K = 4096 and 16384 timings made from a dirty tree (a timing: rerun on a quiet machine)",
    "results/throughput/": "throughput: commit without the dirty flag",
    "results/under-load/": "the earlier CPU's rows, from before provenance",
}
"""Record files without a full provenance, by folder, each to be rerun and taken off. Everything else under results/
must name its commit and a clean tree."""


def _keys(value, depth: int = 0) -> dict:
    """The keys of a record and of its nested dicts (three levels), with their values."""
    found: dict = {}
    if isinstance(value, dict) and depth < 3:
        for key, inner in value.items():
            found.setdefault(key, inner)
            for k, v in _keys(inner, depth + 1).items():
                found.setdefault(k, v)
    return found


def record_provenance_problem(record) -> str | None:
    """Why a record lacks a full provenance (None: it names a commit and a clean tree)."""
    keys = _keys(record)
    if not (keys.get("git_commit") or keys.get("commit")):
        return "no commit"
    if keys.get("git_dirty") is not False:
        return "no clean-tree flag" if "git_dirty" not in keys else "made from a dirty tree"
    return None


def test_every_record_file_under_results_has_a_clean_provenance():
    """Every JSON and JSON-lines record under results/ (episodes, summaries, benchmarks), but the inputs and the
    folders listed as awaiting a rerun, names the commit it was made at and that the tree was clean."""
    results = REPO / "results"
    problems, awaiting_seen = [], set()
    for file in sorted(results.glob("**/*")):
        if file.suffix not in (".json", ".jsonl") or file.name in INPUT_FILES:
            continue
        text = file.read_text()
        records = [json.loads(line) for line in text.splitlines() if line.strip()] if file.suffix == ".jsonl" \
            else [json.loads(text)]
        problem = next((p for p in map(record_provenance_problem, records) if p), None)
        if problem is None:
            continue
        where = str(file.relative_to(REPO))
        prefix = next((p for p in AWAITING_PROVENANCE if where.startswith(p)), None)
        if prefix is None:
            problems.append(f"{where}: {problem}")
        else:
            awaiting_seen.add(prefix)
    assert not problems, f"{len(problems)} record files lack a clean provenance, e.g. {problems[:5]}"
    done = set(AWAITING_PROVENANCE) - awaiting_seen
    assert not done, f"every record in {sorted(done)} has its provenance now: take it off AWAITING_PROVENANCE"


def test_the_provenance_check_by_hand():
    assert record_provenance_problem({"provenance": {"git_commit": "abc", "git_dirty": False}}) is None
    assert record_provenance_problem({"commit": "abc", "git_dirty": False}) is None
    assert record_provenance_problem({"commit": "abc"}) == "no clean-tree flag"
    assert record_provenance_problem({"commit": "abc", "git_dirty": True}) == "made from a dirty tree"
    assert record_provenance_problem({"accuracy": 0.1}) == "no commit"
