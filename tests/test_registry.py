"""One controller registry for the CLI, the suites and collection; third parties register by entry point."""

import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from mobipush.core import Diagnostics
from mobipush.registry import ControllerEntry, ControllerError, ControllerRegistry, ControllerRequest, default_registry

PLUGIN = '''
import numpy as np

from mobipush.core import Diagnostics
from mobipush.registry import ControllerEntry


class Straight:
    """Push straight ahead at a fixed speed."""

    def __init__(self, speed):
        self.speed = speed
        self.diagnostics = Diagnostics()

    def reset(self, seed=None):
        self.diagnostics.clear()

    def act(self, state, goal):
        return np.array([self.speed, 0.0])


ENTRY = ControllerEntry("straight", build=lambda request: Straight(0.3), settings=lambda request: {"speed": 0.3},
                        description="a straight push (test plugin)")
'''


class Still:
    def __init__(self):
        self.diagnostics = Diagnostics()

    def reset(self, seed=None):
        pass

    def act(self, state, goal):
        return np.zeros(2)


def test_builtins_and_one_registration_is_all_it_takes():
    registry = default_registry(plugins=False)
    assert registry.names(pushing=True) == ("mppi", "adaptive", "sac")
    assert set(registry.names(pushing=False)) == {"navigation", "random"}
    registry.register(ControllerEntry("still", build=lambda r: Still(), settings=lambda r: {"limits": r.limits}))
    assert "still" in registry.names(pushing=True)
    assert isinstance(registry.build("still"), Still)
    assert registry.settings("still", ControllerRequest(limits="real")) == {"limits": "real"}
    with pytest.raises(ControllerError, match="already registered"):
        registry.register(ControllerEntry("still", build=lambda r: Still()))
    with pytest.raises(ControllerError, match="unknown controller 'pid'.*mppi"):
        registry.build("pid")
    with pytest.raises(ControllerError, match="name"):
        registry.register(ControllerEntry("a:b", build=lambda r: Still()))
    with pytest.raises(ControllerError, match="ControllerEntry"):
        ControllerRegistry().register(lambda r: Still())


def test_settings_follow_the_request():
    registry = default_registry(plugins=False)
    assert registry.settings("mppi", ControllerRequest(samples=1024))["mppi"]["samples"] == 1024
    assert registry.settings("mppi")["mppi"]["samples"] == 256
    assert registry.settings("adaptive", ControllerRequest(obj="cylinder"))["adaptive"]["push_direction"] == "line"
    assert registry.settings("adaptive")["adaptive"]["push_direction"] == "face"


def test_mppi_ablation_options_reach_the_controller_and_its_record(tmp_path):
    from mobipush.models.analytical import QuasiStaticPushModel
    from mobipush.models.checkpoint import save
    from mobipush.spec.objects import parse_object_spec

    registry = default_registry(plugins=False)
    request = ControllerRequest(options={"weights": {"c3_variance": 0.0}, "members": 1, "propagation": "members"})
    settings = registry.settings("mppi", request)
    assert settings["pushing"]["weights"]["c3_variance"] == 0.0 and settings["members"] == 1
    assert settings["pushing"]["weights"]["c4_angle"] == registry.settings("mppi")["pushing"]["weights"]["c4_angle"]
    controller = registry.build("mppi", request)
    assert controller.cost.weights.c3_variance == 0.0 and controller.model.members == 1
    assert controller.rollout.propagation == "members" and "members" not in registry.settings("mppi")
    with pytest.raises(ControllerError, match="weights.*c3_varianc"):
        registry.settings("mppi", ControllerRequest(options={"weights": {"c3_varianc": 0.0}}))
    with pytest.raises(ControllerError, match="needs an ensemble"):
        analytical = save(QuasiStaticPushModel(parse_object_spec("box")), tmp_path / "analytical")
        registry.build("mppi", ControllerRequest(model=str(analytical), options={"members": 1}))


@pytest.fixture()
def plugin_path(tmp_path):
    (tmp_path / "mobipush_plugin_demo.py").write_text(PLUGIN)
    info = tmp_path / "mobipush_plugin_demo-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: mobipush-plugin-demo\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[mobipush.controllers]\nstraight = mobipush_plugin_demo:ENTRY\n")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(tmp_path), os.environ.get("PYTHONPATH", "")]))
    return env


def test_a_third_party_controller_registers_through_its_entry_point(plugin_path, tmp_path):
    code = "from mobipush.registry import default_registry; import json; print(json.dumps(default_registry().names()))"
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=plugin_path, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "straight" in json.loads(proc.stdout.strip().splitlines()[-1])
    # ... and is a controller like the others for the command line and the suites
    proc = subprocess.run([sys.executable, "-m", "mobipush.cli", "push", "--controller", "straight", "--goal", "2,0",
                           "--json"], capture_output=True, text=True, env=plugin_path, timeout=300)
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    assert result["controller"] == "straight" and result["path_length_object"] > 1.0
    suite = tmp_path / "s.toml"
    suite.write_text(textwrap.dedent('''
        name = "plugin"
        goals = [[2.0, 0.0]]
        seeds = 1
        controllers = ["straight"]
    '''))
    proc = subprocess.run([sys.executable, "-m", "mobipush.cli", "bench", "--suite", str(suite), "--out",
                           str(tmp_path / "out"), "--workers", "1", "--no-figures", "--json"],
                          capture_output=True, text=True, env=plugin_path, timeout=300)
    assert proc.returncode == 0, proc.stderr
    record = json.loads(next((tmp_path / "out" / "episodes").glob("*.json")).read_text())
    assert record["controller"] == "straight" and record["settings"] == {"speed": 0.3}


def test_collection_policies_come_from_the_registry(tmp_path):
    from mobipush.collection import CollectionConfig, collect

    manifest = collect(CollectionConfig(episodes=1, seed=3, policy="controller:adaptive", max_steps=30),
                       tmp_path / "d", workers=1)
    assert manifest["episodes"] == 1 and manifest["policy"] == "controller:adaptive"
