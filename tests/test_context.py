"""One model for many objects: the context inputs, conditioning, and inferring mass and friction online."""

import json
import math

import numpy as np
import pytest
import torch

from mobipush.errors import InputError
from mobipush.models.context import (
    CONTEXT_FEATURES,
    ContextEstimator,
    candidate_contexts,
    condition,
    contextual_config,
    is_contextual,
    object_context,
    with_context,
)
from mobipush.models.ensemble import EnsembleConfig, GaussianEnsemble
from mobipush.models.features import Transitions
from mobipush.models.training import TrainConfig, fit


def test_object_context_by_hand():
    assert CONTEXT_FEATURES == ("cylinder", "half_depth", "half_face", "mass", "friction")
    assert object_context("box") == pytest.approx([0.0, 0.16, 0.24, 4.0, 0.3])
    assert object_context("cylinder") == pytest.approx([1.0, 0.2, 0.2, 3.0, 0.3])
    assert object_context("box:mass=8,friction=0.5")[3:] == pytest.approx([8.0, 0.5])
    assert object_context({"kind": "box", "length": 0.5, "width": 0.3, "height": 0.3, "mass": 2.0, "friction": 0.4,
                           "radius": 0.0, "name": "crate"}) == pytest.approx([0.0, 0.15, 0.25, 2.0, 0.4])


def test_conditioning_folds_the_context_into_the_bias_exactly():
    torch.manual_seed(0)
    model = GaussianEnsemble(contextual_config(EnsembleConfig(members=2, layers=2, width=16)))
    model.set_normalisation(torch.randn(17) * 0.1, torch.rand(17) + 0.5, torch.zeros(6), torch.ones(6))
    c = object_context("box:mass=6,friction=0.45")
    plain = condition(model, c)
    assert is_contextual(model) and not is_contextual(plain) and plain.config.in_dim == 12
    z = torch.randn(50, 12)
    with torch.no_grad():
        full = model.shared_forward(torch.cat([z, torch.as_tensor(c, dtype=z.dtype).expand(50, 5)], dim=1))
        folded = plain.shared_forward(z)
    for a, b in zip(full, folded):
        torch.testing.assert_close(a, b, atol=1e-5, rtol=1e-5)
    assert plain.metadata["conditioned_on"]["mass"] == 6.0
    with pytest.raises(InputError, match="takes no object context"):
        condition(plain, c)


def _synthetic(mass: float, n: int, rng: np.random.Generator) -> Transitions:
    """Pairs whose object moves ``0.02 * cmd_vx / mass`` along x (heavier: slower), with a little noise."""
    inputs = rng.normal(size=(n, 12))
    inputs[:, 9] = rng.uniform(0.1, 0.5, n)  # the command's speed along the object's x
    targets = np.zeros((n, 6))
    targets[:, 0] = 0.02 * inputs[:, 9] / mass + rng.normal(scale=1e-4, size=n)
    targets[:, 1:] = rng.normal(scale=1e-4, size=(n, 5))
    zeros = np.zeros((n, 1))
    data = Transitions(inputs, targets, zeros[:, 0], zeros[:, 0], np.zeros((n, 5)), np.zeros((n, 6)),
                       np.zeros((n, 2)), np.zeros((n, 6)))
    return with_context(data, np.array([0.0, 0.16, 0.24, mass, 0.3]))


def _concat(parts):
    return Transitions(*(np.concatenate(arrays) for arrays in zip(*parts)))


@pytest.fixture(scope="module")
def trained():
    rng = np.random.default_rng(0)
    masses = (1.0, 2.0, 4.0, 8.0)
    train = _concat([_synthetic(m, 400, rng) for m in masses])
    validation = _concat([_synthetic(m, 100, rng) for m in masses])
    model = GaussianEnsemble(contextual_config(EnsembleConfig(members=2, layers=2, width=32)))
    fit(model, train, validation, TrainConfig(epochs=60, patience=60, lr=3e-3, batch_size=128))
    return model


def test_the_estimator_finds_the_heavy_object_and_predicts_better(trained):
    """On pushes of an 8 kg object, starting from the nominal 2 kg, the estimate moves to the heavy candidate and
    the model conditioned on it predicts the held-out pushes better than the nominal one."""
    rng = np.random.default_rng(1)
    candidates = candidate_contexts("box", masses=[1.0, 2.0, 4.0, 8.0], frictions=[0.3])
    estimator = ContextEstimator(trained, candidates, prior=np.array([0.0, 0.16, 0.24, 2.0, 0.3]), window=30)
    assert estimator.estimate()[0][3] == 2.0  # before any data: the prior
    seen = _synthetic(8.0, 30, rng)
    estimator._inputs.extend(seen.inputs[:, :12])
    estimator._targets.extend(seen.targets)
    best, _ = estimator.estimate()
    assert best[3] == 8.0
    held_out = _synthetic(8.0, 200, rng)

    def nll(context):
        model = condition(trained, context)
        with torch.no_grad():
            mu, var = model.shared_forward(torch.as_tensor(held_out.inputs[:, :12], dtype=torch.float32))
        mu, var = mu.mean(0), var.mean(0) + mu.var(0, unbiased=False)
        t = torch.as_tensor(held_out.targets, dtype=torch.float32)
        return float((0.5 * ((t - mu) ** 2 / var + torch.log(2 * math.pi * var))).sum(1).mean())

    assert nll(best) < nll(np.array([0.0, 0.16, 0.24, 2.0, 0.3])) - 1.0


def test_the_estimator_learns_from_world_frame_transitions_and_refuses_bad_input(trained):
    estimator = ContextEstimator(trained, candidate_contexts("box"), window=3)
    robot, obj = np.array([-0.66, 0.0, 0.0, 0.3, 0.0]), np.zeros(6)
    for _ in range(5):
        estimator.observe(robot, obj, np.array([0.3, 0.0]), obj + np.array([0.01, 0, 0, 0.1, 0, 0]))
    estimator.observe(robot * np.nan, obj, np.zeros(2), obj)  # ignored
    assert len(estimator) == 3 and np.isfinite(estimator.log_likelihoods()).all()
    with pytest.raises(InputError, match="contextual"):
        ContextEstimator(GaussianEnsemble(EnsembleConfig(members=1, layers=1, width=8)), candidate_contexts("box"))
    with pytest.raises(InputError, match="candidates"):
        ContextEstimator(trained, np.zeros((3, 4)))


def test_the_registry_conditions_or_adapts_a_contextual_model(trained, tmp_path):
    from mobipush.control.context_mppi import ContextAdaptingMPPI
    from mobipush.control.pushing import PushingMPPI
    from mobipush.experiments import run_episode
    from mobipush.models.checkpoint import save
    from mobipush.registry import ControllerError, ControllerRequest, default_registry

    folder = save(trained, tmp_path / "contextual")
    registry = default_registry(plugins=False)
    known = registry.build("mppi", ControllerRequest(obj="box:mass=6", model=str(folder), samples=16))
    assert isinstance(known, PushingMPPI) and known.model.config.in_dim == 12
    assert known.model.metadata["conditioned_on"]["mass"] == 6.0
    request = ControllerRequest(obj="box:mass=6", model=str(folder), samples=16, options={"context": "infer"})
    adapting = registry.build("mppi", request)
    assert isinstance(adapting, ContextAdaptingMPPI) and registry.settings("mppi", request)["context"] == "infer"
    result = run_episode(adapting, (1.5, 0.0), seed=0, name="mppi")
    # each push starts from the prior (the thesis box's 4 kg, 0.3: it is not told the 6 kg), with the spec's shape
    assert len(result.commands) > 10 and adapting.history[0][1][3:].tolist() == [4.0, 0.3]
    assert len(adapting.estimator) > 0
    assert np.allclose(adapting.estimator.candidates[:, :3], object_context("box:mass=6")[:3])  # the shape is known
    report = adapting.episode_report()  # what the push inferred, for the episode's record
    assert report["prior"]["mass"] == 4.0 and report["prior"]["friction"] == 0.3
    assert [report["context"][k] for k in ("mass", "friction")] == adapting.history[-1][1][3:].tolist()
    assert len(report["updates"]) == len(adapting.history) - 1
    guessed = registry.build("mppi", ControllerRequest(obj="box:mass=6", model=str(folder), samples=16, options={
        "context": "infer", "prior_mass": 7.0, "prior_friction": 0.5}))
    assert guessed.prior[3:].tolist() == [7.0, 0.5]
    with pytest.raises(ControllerError, match="only with context='infer'"):
        registry.build("mppi", ControllerRequest(model=str(folder), options={"prior_mass": 7.0}))
    with pytest.raises(ControllerError, match="needs a contextual model"):
        registry.build("mppi", ControllerRequest(options={"context": "infer"}))
    with pytest.raises(ControllerError, match="context='guess'"):
        registry.build("mppi", ControllerRequest(model=str(folder), options={"context": "guess"}))


def test_a_suite_record_keeps_the_context_the_push_inferred(trained, tmp_path):
    """An inferring MPPI's episode record carries its final estimate; a plain MPPI's only its plans' cost shares and the
    precision they ran in."""
    from mobipush.experiments.execution import ControllerCache, EpisodeSpec, run_one
    from mobipush.experiments.suites import SuiteConfig
    from mobipush.models.checkpoint import save

    folder = save(trained, tmp_path / "contextual")
    suite = SuiteConfig(name="tiny", objects=("box:mass=6",), controllers=("mppi",), goals=((1.5, 0.0),), seeds=1,
                        samples=16, model=str(folder), controller_options={"mppi": {"context": "infer"}})
    cache = ControllerCache(suite)
    record = run_one(suite, EpisodeSpec("box:mass=6", (1.5, 0.0), "mppi", suite.first_seed), False, cache)
    report = record["controller_report"]
    assert report["prior"]["mass"] == 4.0 and set(report["context"]) == set(CONTEXT_FEATURES)
    assert report["context"]["mass"] in candidate_contexts("box:mass=6")[:, 3]
    assert json.loads(json.dumps(record))["controller_report"] == report  # JSON as written
    plain = SuiteConfig(name="tiny", objects=("box",), controllers=("mppi",), goals=((1.5, 0.0),), seeds=1, samples=16)
    plain_report = run_one(plain, EpisodeSpec("box", (1.5, 0.0), "mppi", plain.first_seed), False)["controller_report"]
    assert set(plain_report) == {"cost_shares", "matmul_dtype"}
    assert set(report["cost_shares"]) == set(plain_report["cost_shares"])
    assert report["matmul_dtype"] in ("float32", "bfloat16") and plain_report["matmul_dtype"] in ("float32", "bfloat16")


def test_a_tiny_family_trains_one_contextual_model(tmp_path):
    """collect-family then train --context: every object's data in one model, each evaluated conditioned on it."""
    import json

    from typer.testing import CliRunner

    from mobipush.cli import app
    from mobipush.collection.family import FamilyConfig, collect_family
    from mobipush.data.family import family_datasets
    from mobipush.models import load_model

    family = collect_family(FamilyConfig(objects=2, episodes=12, seed=3), tmp_path / "family", workers=1)
    assert len(family["objects"]) == 2 and family["objects"][0].split(":")[0] in ("box", "cylinder")
    assert FamilyConfig(objects=3, episodes=12, seed=3).object_spec(1) == family["objects"][1]  # a prefix
    with pytest.raises(InputError, match="other settings"):
        collect_family(FamilyConfig(objects=2, episodes=5, seed=3), tmp_path / "family", workers=1)
    folders = family_datasets(tmp_path / "family")
    result = CliRunner().invoke(app, ["train", "--data", str(tmp_path / "family"), "--out", str(tmp_path / "model"),
                                      "--context", "--epochs", "3", "--members", "2", "--layers", "2", "--width",
                                      "16", "--json"])
    assert result.exit_code == 0, result.output
    model = load_model(tmp_path / "model")
    assert is_contextual(model) and model.metadata["context_features"] == list(CONTEXT_FEATURES)
    assert [d["data"] for d in model.metadata["datasets"]] == [str(f) for f in folders]
    assert json.loads(result.output)["epochs"] == 3
    twice = CliRunner().invoke(app, ["train", "--data", str(folders[0]), "--data", str(folders[1]), "--out",
                                     str(tmp_path / "m2")])
    assert twice.exit_code != 0 and "--context" in str(twice.exception)
