"""Installing beside other software: compatible ranges in pyproject.toml, exact versions in requirements.lock
(what the README's commands and CI install), and `mobipush doctor`."""

import importlib.util
import json
import tomllib
from pathlib import Path

from _cli import run_cli
from packaging.requirements import Requirement
from packaging.version import Version

ROOT = Path(__file__).resolve().parents[1]


def requirements() -> list[Requirement]:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    reqs = [Requirement(r) for r in project["dependencies"]]
    for extra in project["optional-dependencies"].values():
        reqs += [Requirement(r) for r in extra]
    return reqs


def locked() -> dict[str, Version]:
    pins = {}
    for line in (ROOT / "requirements.lock").read_text().splitlines():
        if line and not line.startswith("#"):
            name, _, version = line.partition("==")
            pins[name.lower().replace("_", "-")] = Version(version)
    return pins


def test_dependencies_are_ranges_and_the_lock_pins_each_inside_its_range():
    pins = locked()
    for req in requirements():
        assert not any(s.operator == "==" for s in req.specifier), f"{req} is pinned in pyproject.toml; pin it in the lock"
        assert req.specifier, f"{req.name} has no range"
        name = req.name.lower().replace("_", "-")
        assert name in pins, f"{req.name} is not in requirements.lock (python scripts/lock.py)"
        assert req.specifier.contains(pins[name], prereleases=True), f"the lock's {name}=={pins[name]} is outside {req}"


def test_the_readme_and_ci_install_from_the_lock():
    readme = (ROOT / "README.md").read_text()
    commands = [line for line in readme.splitlines() if "pip install" in line][:2]
    assert len(commands) == 2 and all("-c requirements.lock" in c for c in commands)
    ci = (ROOT / ".ci" / "run").read_text()
    assert ci.count("-c requirements.lock") == 2  # the test environment and the wheel check


def test_doctor_reports_each_part_and_how_to_get_it(monkeypatch):
    proc = run_cli("doctor", "--json", timeout=300)
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout.splitlines()[-1])
    assert set(report["checks"]) == {"ros2", "ros1", "rosbags", "foxglove", "ray", "cuda", "egl", "ffmpeg"}
    assert report["checks"]["ros2"]["usable"] == (importlib.util.find_spec("rclpy") is not None)
    for check in report["checks"].values():
        assert check["usable"] or check["fix"]
    from mobipush.cli import doctor

    real = importlib.util.find_spec
    monkeypatch.setattr(doctor.importlib.util, "find_spec", lambda name: None if name == "ray" else real(name))
    ray = doctor.run_checks(["ray"])["ray"]
    assert not ray["usable"] and 'pip install -e ".[ray]"' in ray["fix"]
