import os
import tempfile
from pathlib import Path

import pytest
import torch

os.environ.setdefault("MUJOCO_GL", "egl")
# the matmul-precision timings of this test session (mobipush.control.precision) stay out of the user's cache
os.environ.setdefault("MOBIPUSH_CACHE_DIR", tempfile.mkdtemp(prefix="mobipush-test-cache-"))

# In-process planning on one torch thread, as the command line and the suites plan (mobipush.control.threads): with
# torch's default (every core) a test's small matmuls wait at each barrier for a thread that another process holds,
# and the test runs 10x slower whenever anything else loads the machine (a K = 64 push: 20 s against 1.9 s on one
# thread beside two busy processes on the 2-core machine). Tests of the thread choice set their own counts.
torch.set_num_threads(1)


@pytest.fixture(scope="session")
def tiny_data(tmp_path_factory):
    """A 12-episode navigation dataset collected through the CLI."""
    from _cli import run_cli

    out = tmp_path_factory.mktemp("tiny") / "ds"
    proc = run_cli("collect", "--out", str(out), "--episodes", "12", "--seed", "5", "--workers", "1")
    assert proc.returncode == 0, proc.stderr
    return out


def load_benchmark(name: str):
    """A script of ``benchmarks/`` (``name`` without ``.py``) imported as a module, for testing its functions."""
    import importlib.util

    script = Path(__file__).resolve().parents[1] / "benchmarks" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(name, script)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


REAL_TIME_FILES = ("test_ros_e2e.py", "test_ros2_e2e.py")
"""Tests that push in real time through a ROS stack of several processes: with pytest-xdist (the default run, see
pyproject.toml) they share one worker, so that two stacks never compete for the cores at once."""


def pytest_collection_modifyitems(config, items):
    for item in items:
        if item.path.name in REAL_TIME_FILES:
            item.add_marker(pytest.mark.xdist_group("ros-real-time"))
