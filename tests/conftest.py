import os

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")


@pytest.fixture(scope="session")
def tiny_data(tmp_path_factory):
    """A 12-episode navigation dataset collected through the CLI."""
    from _cli import run_cli

    out = tmp_path_factory.mktemp("tiny") / "ds"
    proc = run_cli("collect", "--out", str(out), "--episodes", "12", "--seed", "5", "--workers", "1")
    assert proc.returncode == 0, proc.stderr
    return out
