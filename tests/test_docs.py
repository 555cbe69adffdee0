"""The documentation site builds with --strict (no broken link, no docstring the API pages cannot render) and its
generated pages cover every command."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from mobipush.cli import click_command

ROOT = Path(__file__).resolve().parent.parent


@pytest.mark.skipif(shutil.which("mkdocs") is None and not (Path(sys.executable).parent / "mkdocs").exists(),
                    reason="mkdocs is a dev dependency (pip install -e '.[dev]')")
def test_docs_build_strict_and_cover_every_command(tmp_path):
    site = tmp_path / "site"
    proc = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-d", str(site)], cwd=ROOT,
                          capture_output=True, text=True, timeout=600, env=os.environ | {"NO_MKDOCS_2_WARNING": "1"})
    assert proc.returncode == 0, proc.stderr[-3000:]
    cli_page = (site / "cli" / "index.html").read_text()
    for name in click_command().commands:
        assert f"mobipush {name} [OPTIONS]" in cli_page, name
    assert "--goal X,Y" in cli_page
    api_page = (site / "api" / "index.html").read_text()
    for name in ("PushState", "run_episode", "PushingMPPI", "World", "VideoWriter"):
        assert name in api_page, name
    assert (site / "results" / "demo" / "push.gif").is_file()


SPEED_RECORDS = ("avx2-cpu", "avx512-cpu")
"""The README speed table's records under ``results/speed/``, one per CPU, in the table's order."""


def test_the_readme_speed_table_is_the_committed_records():
    """The README's speed table is made from ``results/speed/{avx2,avx512}-cpu.json`` and
    ``results/under-load/rows.json`` (``benchmarks/controller_speed.py``), not typed by hand."""
    import json

    from conftest import load_benchmark

    root = Path(__file__).resolve().parents[1]
    readme = (root / "README.md").read_text()
    table = readme.split("<!-- speed-table:start -->\n", 1)[1].split("<!-- speed-table:end -->", 1)[0].strip()
    records = [json.loads((root / "results" / "speed" / f"{name}.json").read_text()) for name in SPEED_RECORDS]
    earlier = json.loads((root / "results" / "under-load" / "rows.json").read_text())
    assert table == load_benchmark("controller_speed").readme_table(records, earlier)
    assert [r["machine"]["isa_family"] for r in records] == ["avx2", "avx512"]
    assert not any(r["git_dirty"] for r in records)


def test_the_readme_robots_table_is_the_committed_records():
    """The README's robots table is the pooled rows of ``results/robots/evaluation/suite/summary.json`` (``mobipush
    bench --suite results/robots/suite.toml --block evaluation``: the held-out seeds), every record of it from one
    clean commit."""
    import json

    from mobipush.experiments.provenance import common_provenance
    from mobipush.experiments.robots import pooled_table

    root = Path(__file__).resolve().parents[1]
    readme = (root / "README.md").read_text()
    table = readme.split("<!-- robots-table:start -->\n", 1)[1].split("<!-- robots-table:end -->", 1)[0].strip()
    summary = json.loads((root / "results" / "robots" / "evaluation" / "suite" / "summary.json").read_text())
    assert summary["complete"] and table == pooled_table(summary).strip()
    folder = root / "results" / "robots" / "evaluation" / "suite"
    records = [json.loads(f.read_text()) for f in folder.glob("*/episodes/*.json")]
    assert len(records) == 3 * 6 * 30 * 2 and {r["seed"] for r in records} == set(range(100000, 100030))
    provenance = common_provenance(records, "results/robots/evaluation/suite")
    assert provenance is not None and not provenance["git_dirty"]
