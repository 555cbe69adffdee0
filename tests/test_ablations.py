"""The ablation study: variants of the MPPI on the default's seeds, compared pair by pair."""

import json

import pytest

from mobipush.errors import InputError
from mobipush.experiments import SuiteConfig
from mobipush.experiments.ablations import (
    BUILTIN_STUDIES,
    DEFAULT,
    Ablation,
    AblationStudy,
    report_study,
    run_study,
    variant_rows,
)

BASE = SuiteConfig(name="tiny-ablations", goals=((2.0, 1.0),), seeds=2, controllers=("mppi",), samples=32)


def _record(variant, seed, success, accuracy):
    return {"controller": variant, "object": "box", "goal": [3.0, 0.0], "seed": seed, "success": success,
            "success_at_0_1": success and accuracy < 0.1, "accuracy": accuracy, "time": 10.0}


def test_variant_rows_pair_each_variant_with_the_default_by_hand():
    study = AblationStudy("s", BASE, (Ablation("worse", "by hand"),))
    records = [_record(DEFAULT, s, True, 0.10) for s in range(8)]
    records += [_record("worse", s, s != 0, 0.10 + 0.01 * s) for s in range(8)]  # seed 0 fails, the rest worse
    (row,) = variant_rows(study, records)
    assert row.success == pytest.approx(7 / 8) and row.success_difference == pytest.approx(-1 / 8)
    # accuracy over the 7 pairs where both succeeded: +0.01 .. +0.07, mean +0.04
    assert row.pairs == 7 and row.accuracy_difference == pytest.approx(0.04)
    assert row.accuracy_ci[0] > 0 and row.accuracy_ci[1] < 0.08 and row.accuracy == pytest.approx(0.14)


def test_a_tiny_study_runs_every_variant_on_the_defaults_seeds(tmp_path):
    study = AblationStudy("tiny", BASE, (
        Ablation("no-variance-cost", "C3 = 0", {"controller_options": {"mppi": {"weights": {"c3_variance": 0.0}}}}),
        Ablation("trajectory-sampling", "members", {"controller_options": {"mppi": {"propagation": "members"}}}),
    ))
    records = run_study(study, tmp_path, workers=1)
    assert len(records) == 6
    seeds = {m.name: sorted(json.loads(f.read_text())["seed"] for f in (tmp_path / m.name / "episodes").glob("*.json"))
             for m in study.members}
    assert seeds == {DEFAULT: [10000, 10001], "no-variance-cost": [10000, 10001], "trajectory-sampling": [10000, 10001]}
    cost = json.loads(next((tmp_path / "no-variance-cost" / "episodes").glob("*.json")).read_text())
    assert cost["settings"]["pushing"]["weights"]["c3_variance"] == 0.0
    summary = report_study(study, tmp_path, figures=True)
    assert summary["complete"] and [v["variant"] for v in summary["variants"]] == ["no-variance-cost",
                                                                                   "trajectory-sampling"]
    text = (tmp_path / "summary.md").read_text()
    assert "| default |" in text and "| trajectory-sampling |" in text and "## Provenance" in text
    assert (tmp_path / "ablations.png").stat().st_size > 10000
    assert (tmp_path / "ablations.csv").read_text().startswith("variant,question,")


def test_the_built_in_study_and_bad_studies():
    study = BUILTIN_STUDIES["ablations"]
    assert [m.name for m in study.members][:2] == [DEFAULT, "no-variance-cost"]
    assert all(m.controllers == ("mppi",) and m.seeds == 30 and len(m.goals) == 6 for m in study.members)
    assert {m.name: m.samples for m in BUILTIN_STUDIES["ablations-samples"].members}["k1024"] == 1024
    with pytest.raises(InputError, match="not 'default'"):
        AblationStudy("x", BASE, (Ablation(DEFAULT, "twice"),))
    with pytest.raises(InputError, match="changes \\['seeds'\\]"):
        AblationStudy("x", BASE, (Ablation("more", "seeds", {"seeds": 100}),))
    with pytest.raises(InputError, match="runs the MPPI only"):
        study.with_overrides(controllers=["adaptive"])


def test_every_model_of_the_built_in_study_is_committed_and_drives_the_rollout():
    """The study's model variants point at committed checkpoints that the MPPI rollout accepts."""
    import subprocess
    from pathlib import Path

    from mobipush.control.push_dynamics import PushRollout
    from mobipush.models import load_model

    root = Path(__file__).resolve().parents[1]
    paths = {m.model for m in BUILTIN_STUDIES["ablations"].members if m.model != "default"}
    assert {Path(p).name for p in paths} == {"five-member", "det-mlp", "det-ensemble", "pnn", "lstm", "mdn"}
    tracked = subprocess.run(["git", "ls-files", "results"], cwd=root, capture_output=True, text=True)
    for path in sorted(paths):
        model = load_model(root / path)
        PushRollout(model)  # raises for a model the rollout cannot drive
        if tracked.returncode == 0 and tracked.stdout:  # in a git checkout: the files are committed, not just here
            assert f"{path}/config.json" in tracked.stdout.splitlines(), f"{path} is not committed"
    assert load_model(root / "results/ablations/models/five-member").members == 5


def test_the_objects_context_study_pushes_unseen_objects_with_the_committed_family_model():
    import subprocess
    from pathlib import Path

    from mobipush.experiments.ablations import FAMILY_MODEL, UNSEEN_OBJECTS
    from mobipush.models import load_model
    from mobipush.models.context import CONTEXT_FEATURES, is_contextual
    from mobipush.spec.objects import parse_object_spec

    root = Path(__file__).resolve().parents[1]
    study = BUILTIN_STUDIES["objects-context"]
    assert [m.name for m in study.members] == [DEFAULT, "family-known", "family-infer"]
    assert [m.controller_options["mppi"]["context"] for m in study.members[1:]] == ["known", "infer"]
    # the per-object baseline is made from navigation data, as the family's data is, not the learned models
    assert [m.model for m in study.members] == ["navigation", FAMILY_MODEL, FAMILY_MODEL]
    model = load_model(root / FAMILY_MODEL)
    assert is_contextual(model) and model.config.in_dim == 12 + len(CONTEXT_FEATURES)
    family = {d["object"]["name"] for d in model.metadata["datasets"]}
    assert len(family) == 40
    for spec in (*UNSEEN_OBJECTS, *study.base.objects):  # none of the study's objects was trained on
        assert parse_object_spec(spec).name not in family
    tracked = subprocess.run(["git", "ls-files", "results"], cwd=root, capture_output=True, text=True)
    if tracked.returncode == 0 and tracked.stdout:
        assert f"{FAMILY_MODEL}/config.json" in tracked.stdout.splitlines()


def test_the_objects_models_study_compares_learned_navigation_and_box_models():
    from mobipush.core.assets import asset_path
    from mobipush.models.resolve import model_folder

    study = BUILTIN_STUDIES["objects-models"]
    assert [m.name for m in study.members] == [DEFAULT, "navigation-model", "box-model"]
    folders = {(m.name, obj): model_folder(m.model, obj).name for m in study.members for obj in study.base.objects}
    assert folders == {(DEFAULT, "cylinder"): "cylinder-learned", (DEFAULT, "extra-box"): "extra-box-learned",
                       ("navigation-model", "cylinder"): "cylinder-sim", ("navigation-model", "extra-box"): "extra-box-sim",
                       ("box-model", "cylinder"): "box-sim", ("box-model", "extra-box"): "box-sim"}
    assert model_folder("default", "cylinder") == asset_path("models/cylinder-learned")


def test_short_object_names_label_the_study_figure():
    from mobipush.viz.experiments import short_object_name

    assert short_object_name("box:mass=8,friction=0.5") == "box m8 f0.5"
    assert short_object_name("cylinder:radius=0.15,height=0.40") == "cylinder r0.15 h0.40"
    assert short_object_name("extra-box") == "extra-box"
