"""The dynamics-model interface of the planner: every architecture drives PushingMPPI, one forward pass."""

import json

import numpy as np
import pytest
import torch
from _cli import run_cli

from mobipush.control import MPPIConfig, PushingMPPI
from mobipush.control.push_dynamics import PushRollout, rollout_state
from mobipush.core import PushState
from mobipush.errors import InputError
from mobipush.models import EnsembleConfig, FusedEnsemble, GaussianEnsemble, StepDynamics, load
from mobipush.models.training import TrainConfig
from mobipush.models.workflow import train_model
from mobipush.models.zoo import ARCHITECTURES

START = PushState.from_poses([-0.66, 0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.1, 0.0, 0.0, 0.0], time=0.0)


class StepOnly:
    """Hides an ensemble's fast path: what a third-party model offers."""

    kind = "wrapped"

    def __init__(self, model):
        self.model = model

    def initial_hidden(self, batch):
        return None

    def rollout_step(self, inputs, hidden=None):
        return self.model.rollout_step(inputs, hidden)


def test_fused_and_generic_rollouts_agree():
    torch.manual_seed(0)
    model = GaussianEnsemble(EnsembleConfig(members=3, layers=2, width=32))
    model.set_normalisation(torch.zeros(12), torch.full((12,), 0.5), torch.zeros(6), torch.full((6,), 0.01))
    model.eval()
    assert isinstance(model, FusedEnsemble) and not isinstance(StepOnly(model), FusedEnsemble)
    fused = PushRollout(model, matmul_dtype="float32")
    generic = PushRollout(StepOnly(model))
    assert fused.fused and not generic.fused
    x0 = torch.as_tensor(rollout_state(START.robot, START.object), dtype=torch.float32)
    actions = torch.rand(64, 10, 2) * torch.tensor([0.5, 1.0]) - torch.tensor([0.0, 0.5])
    with torch.no_grad():
        a, b = fused.rollout(x0, actions), generic.rollout(x0, actions)
    assert torch.allclose(a[..., :11], b[..., :11], atol=1e-5)  # robot and object
    assert torch.allclose(a[..., 11], b[..., 11], rtol=1e-3, atol=1e-10)  # the position variance
    step = fused.step(x0.expand(64, 14), actions[:, 0])  # the reference step agrees with the rollout
    assert torch.allclose(step[:, :11], a[:, 0, :11], atol=1e-5)


def test_what_is_not_a_model_is_refused_with_its_name():
    with pytest.raises(InputError, match="dict cannot drive the MPPI rollout"):
        PushingMPPI({"weights": []})


@pytest.fixture(scope="module")
def every_architecture(tiny_data, tmp_path_factory):
    root = tmp_path_factory.mktemp("archs")
    folders = {}
    for arch in ARCHITECTURES:
        folders[arch] = root / arch
        train_model(tiny_data, folders[arch], arch, train=TrainConfig(epochs=1, patience=1))
    return folders


def test_every_architecture_drives_pushing_mppi(every_architecture):
    for arch, folder in every_architecture.items():
        model = load(folder)
        assert isinstance(model, StepDynamics), arch
        ctrl = PushingMPPI(model, MPPIConfig(samples=16, horizon=5))
        for step in range(3):
            state = PushState.from_poses(START.robot, START.object, time=0.1 * step)
            command = ctrl.act(state, (3.0, 0.0))
            assert command.shape == (2,) and np.all(np.isfinite(command)), arch
            assert 0.0 <= command[0] <= 0.5 and abs(command[1]) <= 0.5, arch
        assert ctrl.rollout.fused == (model.kind == "ensemble"), arch


@pytest.mark.parametrize("arch", ["lstm", "analytical"])
def test_push_cli_with_a_checkpoint_of_another_architecture(every_architecture, arch):
    proc = run_cli("push", "--controller", "mppi", "--model", str(every_architecture[arch]), "--goal", "1.5,0",
                   "--samples", "32", "--json")
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    assert result["controller"] == "mppi" and result["steps"] > 0


def test_push_cli_refuses_a_folder_that_is_no_model(tmp_path):
    (tmp_path / "config.json").write_text(json.dumps({"format": "mobipush-model", "version": 1, "kind": "gp"}))
    proc = run_cli("push", "--model", str(tmp_path), "--goal", "3,0")
    assert proc.returncode == 2 and "unknown model kind 'gp'" in proc.stderr and "Traceback" not in proc.stderr
