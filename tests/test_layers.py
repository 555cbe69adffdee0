"""The layering of the README's architecture section holds (import-linter contracts in pyproject.toml), and importing
mobipush has no side effect on the session's plotting backend."""

import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_import_linter_contracts_are_kept():
    lint = shutil.which("lint-imports")
    if lint is None:
        pytest.fail("lint-imports is missing: pip install -e '.[dev]'")
    proc = subprocess.run([lint, "--no-cache"], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-2000:]
    contracts = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"]["contracts"]
    assert len(contracts) >= 5 and f"{len(contracts)} kept, 0 broken" in proc.stdout


def test_importing_mobipush_switches_no_matplotlib_backend(tmp_path):
    """A session that chose its backend keeps it after importing every plotting module of mobipush, and a figure
    made there still writes its PNG (figures draw on their own Agg canvas, not through pyplot)."""
    script = f"""
import matplotlib
matplotlib.use("pdf")
import mobipush.demo, mobipush.viz.experiments, mobipush.viz.models, mobipush.viz.data
import mobipush.viz.learning, mobipush.viz.planning, mobipush.viz.sac, mobipush.viz.style
from mobipush.viz.style import new_figure, save_figure
assert matplotlib.get_backend() == "pdf", matplotlib.get_backend()
fig, ax = new_figure(figsize=(2, 2))
ax.plot([0, 1], [0, 1])
save_figure(fig, {str(tmp_path / "line.png")!r})
"""
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert (tmp_path / "line.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
