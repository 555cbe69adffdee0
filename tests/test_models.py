import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from mobipush.core.assets import asset_path
from mobipush.data import Dataset
from mobipush.geometry import apply_object_delta
from mobipush.models import (
    CheckpointError,
    EnsembleConfig,
    GaussianEnsemble,
    LSTMDynamics,
    MixtureDensityNetwork,
    QuasiStaticPushModel,
    default_model,
    ensemble_moments,
    gaussian_nll,
    load,
    save,
)
from mobipush.models.analytical import mean_support_distance
from mobipush.models.evaluation import evaluate, rollout_windows
from mobipush.models.features import load_transitions, object_targets
from mobipush.models.training import TrainConfig, fit
from mobipush.spec.objects import CYLINDER, THESIS_BOX

DATA = asset_path("datasets/box-sim")


@pytest.fixture(scope="module")
def dataset():
    return Dataset.open(DATA)


@pytest.fixture(scope="module")
def test_split(dataset):
    return load_transitions(dataset, dataset.split(0).test)


def test_targets_compose_back_to_the_trajectory(test_split):
    # eq 3.14-3.15: the true object-frame change, mapped back to W and added, gives the next state
    rebuilt = apply_object_delta(test_split.obj, object_targets(test_split.obj, test_split.next_obj))
    np.testing.assert_allclose(rebuilt, test_split.next_obj, atol=1e-9)


class Oracle:
    """Predicts the recorded change: an open-loop rollout with it must reproduce the recorded trajectory."""

    kind = "oracle"

    def __init__(self, data, starts):
        self.data, self.starts, self.k = data, starts, 0

    def initial_hidden(self, batch):
        self.k = 0
        return None

    def rollout_step(self, inputs, hidden=None):
        if len(inputs) != len(self.starts):  # NLL and timing calls
            return torch.zeros(len(inputs), 6), None, None
        targets = torch.as_tensor(self.data.targets[self.starts + self.k], dtype=torch.float32)
        self.k += 1
        return targets, None, None


def test_model_predicting_true_change_has_zero_rollout_error(test_split):
    starts = rollout_windows(test_split, 20)
    result = evaluate(Oracle(test_split, starts), test_split, 20)
    assert max(result.position_error_mm) < 1e-3 and max(result.angle_error_deg) < 1e-3


def test_gaussian_nll_hand_computed():
    value = gaussian_nll(torch.tensor(0.0), torch.tensor(math.log(4.0)), torch.tensor(2.0))
    assert value.item() == pytest.approx(0.5 * (math.log(4.0) + 1.0 + math.log(2 * math.pi)))


def test_ensemble_moments_eq_3_4_3_5():
    means = torch.tensor([[1.0, 0.0], [3.0, 0.0], [2.0, 3.0]])
    variances = torch.tensor([[0.5, 1.0], [1.5, 1.0], [1.0, 1.0]])
    mu, var = ensemble_moments(means, variances)
    np.testing.assert_allclose(mu.numpy(), [2.0, 1.0])
    # column 0: ((0.5 + 1) + (1.5 + 9) + (1 + 4)) / 3 - 2^2 = 5 / 3; column 1: ((1 + 0) + (1 + 0) + (1 + 9)) / 3 - 1 = 3
    np.testing.assert_allclose(var.numpy(), [5.0 / 3.0, 3.0], rtol=1e-6)


def test_shipped_model_meets_accuracy_and_calibration_goals(test_split):
    model = default_model()
    result = evaluate(model, test_split, 20)
    assert result.position_error_mm[-1] <= 20.0 and result.angle_error_deg[-1] <= 1.5
    assert 0.85 <= result.coverage <= 0.99
    assert model.metadata["data_manifest_sha256"]


def test_variance_grows_away_from_the_data(test_split):
    model = default_model()
    near = torch.as_tensor(test_split.inputs[:500], dtype=torch.float32)
    far = near.clone()
    far[:, 1] += 0.6  # robot 60 cm to the side of the object: never in the data
    far[:, 9] += 0.4  # and commanded faster than the limits allow
    pred_near = model.predict(test_split.robot[:500], test_split.obj[:500], test_split.command[:500])
    mu_n, var_n = ensemble_moments(*model.shared_forward(near))
    mu_f, var_f = ensemble_moments(*model.shared_forward(far))
    assert var_f[:, 0:2].mean() > 5 * var_n[:, 0:2].mean()
    assert pred_near.epistemic.shape == (500, 6) and torch.all(pred_near.variance >= pred_near.epistemic - 1e-12)


def test_predict_api_batched_world_frame():
    model = default_model()
    robot = np.tile([-0.66, 0.0, 0.0, 0.3, 0.0], (4, 3, 1))
    obj = np.zeros((4, 3, 6))
    command = np.tile([0.3, 0.0], (4, 3, 1))
    pred = model.predict(robot, obj, command)
    assert pred.next_object.shape == (4, 3, 6)
    # pushing straight ahead at 0.3 m/s moves the object forward by about 3 cm in 0.1 s
    assert 0.005 < float(pred.mean[0, 0, 0]) < 0.05 and abs(float(pred.mean[0, 0, 1])) < 0.01
    # the same push seen in a rotated world frame is the rotated prediction
    theta = 0.7
    rot = lambda v: np.stack([np.cos(theta) * v[..., 0] - np.sin(theta) * v[..., 1],  # noqa: E731
                              np.sin(theta) * v[..., 0] + np.cos(theta) * v[..., 1]], -1)
    robot_r = robot.copy()
    robot_r[..., 0:2] = rot(robot[..., 0:2])
    robot_r[..., 2] += theta
    obj_r = obj.copy()
    obj_r[..., 2] = theta
    pred_r = model.predict(robot_r, obj_r, command)
    np.testing.assert_allclose(pred_r.mean[..., 0:2].numpy(), rot(pred.mean[..., 0:2].numpy()), atol=1e-6)


@pytest.mark.parametrize("make", [lambda: GaussianEnsemble(EnsembleConfig(members=2, layers=2, width=16)),
                                  lambda: MixtureDensityNetwork(), lambda: LSTMDynamics()])
def test_save_load_round_trip(tmp_path, make):
    model = make()
    save(model, tmp_path / "ckpt", metadata={"x": 1})
    loaded = load(tmp_path / "ckpt")
    x = torch.randn(7, 12)
    a, b = model.rollout_step(x, model.initial_hidden(7)), loaded.rollout_step(x, loaded.initial_hidden(7))
    torch.testing.assert_close(a[0], b[0])
    assert loaded.metadata == {"x": 1}


def test_corrupt_checkpoints_rejected(tmp_path):
    model = GaussianEnsemble(EnsembleConfig(members=2, layers=2, width=16))
    save(model, tmp_path / "c")
    config = json.loads((tmp_path / "c" / "config.json").read_text())
    config["architecture"]["width"] = 32
    (tmp_path / "c" / "config.json").write_text(json.dumps(config))
    with pytest.raises(CheckpointError, match="does not fit"):
        load(tmp_path / "c")
    (tmp_path / "c" / "config.json").write_text("{")
    with pytest.raises(CheckpointError, match="JSON"):
        load(tmp_path / "c")
    save(model, tmp_path / "t")
    weights = tmp_path / "t" / "weights.safetensors"
    weights.write_bytes(weights.read_bytes()[:50])
    with pytest.raises(CheckpointError, match="hash"):
        load(tmp_path / "t")
    proc = subprocess.run([sys.executable, "-m", "mobipush.cli", "evaluate-model", "--model", str(tmp_path / "t"),
                           "--data", str(DATA)], capture_output=True, text=True)
    assert proc.returncode == 2 and "hash" in proc.stderr and "Traceback" not in proc.stderr


def test_training_improves_and_keeps_best_member_weights(dataset):
    split = dataset.split(0)
    train = load_transitions(dataset, split.train[:60])
    val = load_transitions(dataset, split.validation[:10])
    model = GaussianEnsemble(EnsembleConfig(members=2, layers=2, width=32))
    result = fit(model, train, val, TrainConfig(epochs=6, patience=6, lr=2e-3))
    assert result.history[-1] < result.history[0]
    after = model.validation_losses(val).tolist()
    np.testing.assert_allclose(after, result.best_validation, rtol=1e-5)


def test_training_twice_with_one_seed_gives_the_same_weights_whatever_the_generator_held(tmp_path):
    """The seed fixes the initial weights too: torch seeds its generator at random in each new process, so
    ``mobipush train`` gave other weights on every run until ``train_model`` seeded it; another seed, others."""
    from mobipush.models.checkpoint import load
    from mobipush.models.workflow import train_model

    small = EnsembleConfig(members=2, layers=2, width=16)
    weights = []
    for generator_state, seed in ((1, 0), (2, 0), (1, 5)):
        torch.manual_seed(generator_state)  # what the process drew before: must not matter
        train_model(DATA, tmp_path / f"m{generator_state}-{seed}", ensemble=small,
                    train=TrainConfig(epochs=1, patience=1, seed=seed), horizon=2)
        weights.append(torch.cat([p.flatten() for p in load(tmp_path / f"m{generator_state}-{seed}").parameters()]))
    assert torch.equal(weights[0], weights[1])
    assert not torch.equal(weights[0], weights[2])


def test_analytical_sticking_hand_computed():
    model = QuasiStaticPushModel(THESIS_BOX, pusher_friction=0.2)
    c2 = model.c**2
    p = torch.tensor([[-0.16, 0.1]])
    n = torch.tensor([[1.0, 0.0]])
    v_p = torch.tensor([[0.3 * math.cos(0.35), 0.3 * math.sin(0.35)]])  # 20 deg: inside the motion cone
    twist = model.object_twist(p, n, v_p)[0].numpy()
    px, py, vpx, vpy = -0.16, 0.1, float(v_p[0, 0]), float(v_p[0, 1])
    den = c2 + px**2 + py**2
    vx = ((c2 + px**2) * vpx + px * py * vpy) / den
    vy = (px * py * vpx + (c2 + py**2) * vpy) / den
    np.testing.assert_allclose(twist, [vx, vy, (px * vy - py * vx) / c2], rtol=1e-5)
    # sticking: the contact point moves with the pusher
    v_contact = [twist[0] - twist[2] * py, twist[1] + twist[2] * px]
    np.testing.assert_allclose(v_contact, [vpx, vpy], atol=1e-6)


def test_analytical_sliding_hand_computed():
    model = QuasiStaticPushModel(THESIS_BOX, pusher_friction=0.2)
    c2 = model.c**2
    # straight push 10 cm off centre: outside the narrow motion cone, slides along the right edge f = (1, -0.2)
    twist = model.object_twist(torch.tensor([[-0.16, 0.1]]), torch.tensor([[1.0, 0.0]]), torch.tensor([[0.3, 0.0]]))
    m = -0.16 * -0.2 - 0.1 * 1.0
    edge = np.array([1.0, -0.2, m / c2])
    kappa = 0.3 / (edge[0] - edge[2] * 0.1)
    np.testing.assert_allclose(twist[0].numpy(), kappa * edge, rtol=1e-5)
    assert twist[0, 2] < 0  # pusher on the +y side turns the box clockwise
    # centred push: pure translation; pulling away: no motion
    centred = model.object_twist(torch.tensor([[-0.16, 0.0]]), torch.tensor([[1.0, 0.0]]), torch.tensor([[0.3, 0.0]]))
    np.testing.assert_allclose(centred[0].numpy(), [0.3, 0.0, 0.0], atol=1e-7)
    away = model.object_twist(torch.tensor([[-0.16, 0.0]]), torch.tensor([[1.0, 0.0]]), torch.tensor([[-0.3, 0.0]]))
    assert torch.all(away == 0)


def test_mean_support_distance():
    assert mean_support_distance(CYLINDER) == pytest.approx(2 * 0.2 / 3)
    # a square of side a has mean distance a (sqrt(2) + ln(1 + sqrt(2))) / 6 from its centre
    square = THESIS_BOX.__class__("box", length=1.0, width=1.0, height=0.3, mass=1.0, friction=0.3)
    assert mean_support_distance(square, grid=400) == pytest.approx((math.sqrt(2) + math.log(1 + math.sqrt(2))) / 6,
                                                                    rel=1e-3)


def test_folded_layers_drop_subnormal_weights_without_changing_the_rollout(monkeypatch):
    """Subnormal weights slow x86 matmuls about 2x; flushing them must leave every output bit as it was."""
    import torch

    import mobipush.models.ensemble as ensemble
    from mobipush.control.push_dynamics import PushRollout
    from mobipush.models import default_model

    model = default_model()
    tiny = torch.finfo(torch.float32).tiny
    raw = sum(int(((w.abs() < tiny) & (w != 0)).sum()) for w in model.weights)
    assert raw > 0  # the shipped model has some: the case this guards
    layers = model.folded_layers()
    assert all(int(((w.abs() < tiny) & (w != 0)).sum()) == 0 for w in layers.weights + layers.biases)
    x = torch.zeros(14)
    x[0] = -0.66
    actions = torch.rand(64, 20, 2, generator=torch.Generator().manual_seed(0)) * 0.5
    fast = PushRollout(model, matmul_dtype="float32")
    with torch.inference_mode():
        flushed = fast.rollout(x, actions)
        monkeypatch.setattr(ensemble, "flush_subnormals", lambda t: t)  # the layers as they were
        fast._layers["float32"] = model.folded_layers()
        assert any(int(((w.abs() < tiny) & (w != 0)).sum()) for w in fast._layers["float32"].weights)
        assert torch.equal(fast.rollout(x, actions), flushed)


def test_bfloat16_stacks_normalise_inputs_first_so_rollouts_stay_near_float32():
    """Folding the input normalisation into the first layer is exact in float32, but in bfloat16 its bias cancels
    large products: measured on 256 random 20-step pushes from the thesis start, the folded bfloat16 stack ends
    72 mm (mean) from float32's rollout, the normalise-first stack 0.18 mm (the model's own 20-step error is about
    5 mm). ``auto`` takes bfloat16 for large K on CPUs with native bfloat16, so this is the planner's model there."""
    import warnings

    import numpy as np
    import torch

    from mobipush.control.push_dynamics import PushRollout, rollout_state
    from mobipush.models import default_model
    from mobipush.models.interface import LayerStack

    model = default_model()
    stack = model.folded_layers(torch.bfloat16)
    assert stack.dtype == torch.bfloat16 and stack.input_shift is not None
    assert model.folded_layers(None).input_shift is None  # float32 folds
    x0 = torch.tensor(rollout_state(np.array([-0.66, 0.05, 0.1, 0.3, 0.1]), np.zeros(6)), dtype=torch.float32)
    actions = (torch.rand(256, 20, 2, generator=torch.Generator().manual_seed(0)) * torch.tensor([0.6, 1.0])
               + torch.tensor([0.0, -0.5]))
    with torch.inference_mode(), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # bfloat16 is slow where emulated, and says so
        full = PushRollout(model, matmul_dtype="float32").rollout(x0, actions)
        low = PushRollout(model, matmul_dtype="bfloat16")
        normalised = low.rollout(x0, actions)
        folded32 = model.folded_layers(None)
        low._layers["bfloat16"] = LayerStack([w.to(torch.bfloat16) for w in folded32.weights],
                                             [b.to(torch.bfloat16) for b in folded32.biases])
        folded = low.rollout(x0, actions)

    def off(states):
        return float((states[:, -1, 5:7] - full[:, -1, 5:7]).norm(dim=-1).mean())

    assert off(normalised) < 1e-3 and off(folded) > 0.02, (off(normalised), off(folded))


def test_the_zoo_keeps_the_member_count_asked_for():
    """``train --members 5`` builds 5 members (the ensembles once forced 3); the single networks have one."""
    from mobipush.models import zoo
    from mobipush.models.ensemble import EnsembleConfig

    asked = EnsembleConfig(members=5, layers=2, width=16)
    assert zoo.build("pe-ensemble", ensemble=asked).members == 5
    assert zoo.build("det-ensemble", ensemble=asked).members == 5 and not zoo.build("det-ensemble").probabilistic
    assert zoo.build("pe-ensemble").members == 3 and zoo.build("pe-ensemble").probabilistic
    assert zoo.build("pnn", ensemble=asked).members == 1 and zoo.build("det-mlp", ensemble=asked).members == 1


def test_the_shipped_learned_models_are_the_committed_learning_runs_last_rounds():
    """``models/<preset>-learned`` are byte for byte the last-round models of ``results/learning/<preset>``, whose
    round records say how they were made (data, timings, commit)."""
    from pathlib import Path

    from mobipush.core.io import folder_digest
    from mobipush.models.resolve import load_model

    root = Path(__file__).resolve().parents[1] / "results" / "learning"
    for preset in ("cylinder", "extra-box"):
        shipped = asset_path(f"models/{preset}-learned")
        digest = folder_digest(shipped)
        assert digest == folder_digest(root / preset / "model"), preset
        curve = json.loads((root / preset / "curve.json").read_text())
        assert [r["round"] for r in curve] == [0, 1, 2, 3] and curve[-1]["model_sha256"] == digest
        assert load_model(shipped).metadata["object"]["name"] == preset


def test_model_specs_resolve_to_folders_by_object():
    """``default`` is the object's learned model, else its navigation-only model, else the box model;
    ``navigation`` skips the learned one; shipped models go by name; anything else must be a folder, and an
    unknown name lists the shipped ones and the recipes."""
    from mobipush.core.assets import DEFAULT_MODEL, asset_path, shipped_models
    from mobipush.errors import InputError
    from mobipush.models.resolve import model_folder

    box = asset_path(DEFAULT_MODEL)
    shipped = shipped_models()
    assert {"box-sim", "cylinder-sim", "cylinder-learned", "extra-box-sim", "extra-box-learned"} <= set(shipped)
    assert "box-learned" not in shipped  # the box keeps its navigation model: the free-space results are its
    assert model_folder("default") == box and model_folder("default", "box") == box and model_folder("box-sim") == box
    assert model_folder("navigation", "box") == box
    for obj in ("cylinder", "extra-box"):
        assert model_folder("default", obj) == asset_path(f"models/{obj}-learned")
        assert model_folder("navigation", obj) == asset_path(f"models/{obj}-sim")
        assert model_folder(f"{obj}-sim", "box") == asset_path(f"models/{obj}-sim")  # a name ignores the object
    custom = "box:length=0.5,width=0.3,height=0.3,mass=3,friction=0.3"
    assert model_folder("default", custom) == box and model_folder("navigation", custom) == box  # no preset
    with pytest.raises(InputError, match="box-sim.*cylinder-learned") as error:
        model_folder("wooden-crate")
    assert "navigation" in str(error.value)
    assert model_folder("results/ablations/models/five-member").name == "five-member"


def test_under_the_real_limits_the_recipes_take_the_model_of_that_profile():
    """``box-real`` (navigation data collected under the real limits) comes first for the box under the real
    profile, for either recipe and for an object without a preset; an object with no model of that profile keeps
    its own; another robot keeps its own; a named model is taken as named; the sim profile is unchanged."""
    from mobipush.core.assets import DEFAULT_MODEL, asset_path, object_model_names
    from mobipush.models.resolve import load_model, model_folder

    real = asset_path("models/box-real")
    assert object_model_names("box", "default", limits="real") == ("box-real", "box-learned", "box-sim")
    assert object_model_names("box", "navigation", limits="real") == ("box-real", "box-sim")
    assert object_model_names("box", "default", "jackal", "real")[0] == "box-jackal-real"
    for recipe in ("default", "navigation"):
        assert model_folder(recipe, "box", limits="real") == real == model_folder(recipe, limits="real")
        assert model_folder(recipe, "box:mass=6", limits="real") == real  # no preset: the box's of the profile
        assert model_folder(recipe, "box", limits="sim") == asset_path(DEFAULT_MODEL)
    assert model_folder("default", "cylinder", limits="real") == asset_path("models/cylinder-learned")
    assert model_folder("default", "box", "jackal", "real") == asset_path("models/box-jackal-learned")
    assert model_folder("box-sim", "box", limits="real") == asset_path(DEFAULT_MODEL)
    metadata = load_model(real).metadata
    assert metadata["limits"]["name"] == "real" and metadata["limits"]["v_max"] == 0.3


def test_the_shipped_real_limits_model_is_the_one_its_record_made():
    """``models/box-real`` is ``results/real-model/model`` file for file, made by the commands its record names
    (benchmarks/real_limits_model.py) from a clean tree, on the real limits' navigation data."""
    from mobipush.core.io import folder_digest

    record_dir = Path(__file__).resolve().parents[1] / "results" / "real-model"
    record = json.loads((record_dir / "record.json").read_text())
    digest = folder_digest(asset_path("models/box-real"))
    assert digest == folder_digest(record_dir / "model") == record["model_sha256"]
    assert record["collection"]["limits"] == "real" and record["collection"]["episodes"] == 422
    assert record["provenance"]["git_dirty"] is False and record["test"]["position_error_mm_at_horizon"] < 10.0
