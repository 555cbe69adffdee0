"""The ``ablations`` experiment: the free suite's MPPI with one of its choices changed at a time, on the same goals
and seeds as the default, to test the thesis's claims (does modelling uncertainty help? do more samples?).

Output folder layout: ``<out>/<variant>/`` is one suite folder per variant (:mod:`mobipush.experiments.runner`,
resumable on its own), ``default`` among them; ``<out>/summary.md``, ``summary.json``, ``ablations.csv`` and
``ablations.png`` compare each variant with the default, paired on the seeds.
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from mobipush.core.io import atomic_write_bytes
from mobipush.errors import InputError
from mobipush.experiments.execution import episode_specs
from mobipush.experiments.groups import run_group
from mobipush.experiments.provenance import common_provenance, describe_provenance
from mobipush.experiments.report import markdown_report, paired_bootstrap_ci, paired_tests
from mobipush.experiments.runner import load_records
from mobipush.experiments.suites import SuiteConfig
from mobipush.viz.experiments import plot_ablations

DEFAULT = "default"
APPENDIX_A_MODELS = "results/model-comparison/models"
"""The Appendix A models of ``mobipush compare-models`` (paths are relative to the repository root)."""
ABLATION_MODELS = "results/ablations/models"
"""Models trained for the study: ``five-member`` (``mobipush train --members 5``) and ``mdn``."""
FIVE_MEMBERS = f"{ABLATION_MODELS}/five-member"


@dataclass(frozen=True)
class Ablation:
    """One variant: its name (a folder name), what it tests, and the suite fields it changes (``samples``,
    ``model``, ``controller_options``; the MPPI's options are PushingConfig fields, ``weights``, ``critics`` (cost
    terms by name, :func:`mobipush.control.critics.critic_overrides`) and ``members``, see
    :func:`mobipush.registry.make_controller`)."""

    name: str
    question: str
    changes: dict = field(default_factory=dict)


ABLATIONS: tuple[Ablation, ...] = (
    Ablation("no-variance-cost", "uncertainty in the cost: C3 = 0",
             {"controller_options": {"mppi": {"critics": {"variance": {"weight": 0.0}}}}}),
    Ablation("trajectory-sampling", "propagation: each sample follows one member (PETS) instead of the mean",
             {"controller_options": {"mppi": {"propagation": "members"}}}),
    Ablation("moment-matching", "propagation: each step draws from the Gaussian matched to the ensemble's mixture "
             "(PETS's moment matching, one particle per sample)",
             {"controller_options": {"mppi": {"propagation": "moments"}}}),
    Ablation("one-member", "ensemble size 1 (the first of the 3 members)",
             {"controller_options": {"mppi": {"members": 1}}}),
    Ablation("five-member", "ensemble size 5 (5 members trained as the shipped 3 were)", {"model": FIVE_MEMBERS}),
    Ablation("five-member-first-3", "ensemble size 3: the first 3 of the 5-member training",
             {"model": FIVE_MEMBERS, "controller_options": {"mppi": {"members": 3}}}),
    Ablation("five-member-first-1", "ensemble size 1: the first of the 5-member training",
             {"model": FIVE_MEMBERS, "controller_options": {"mppi": {"members": 1}}}),
    *(Ablation(f"model-{arch}", f"Appendix A in the loop: {what}", {"model": f"{APPENDIX_A_MODELS}/{arch}"})
      for arch, what in (("det-mlp", "one deterministic MLP (no variance: C3 sees 0)"),
                         ("det-ensemble", "3 deterministic MLPs (epistemic variance only)"),
                         ("pnn", "one probabilistic network (aleatoric variance only)"),
                         ("lstm", "4 LSTM layers (no variance; hidden state from zero at each plan)"))),
    Ablation("model-mdn", "Appendix A in the loop: a mixture density network of 35 Gaussians (its mixture's mean "
             "and variance)", {"model": f"{ABLATION_MODELS}/mdn"}),
)
"""The variants of the built-in ``ablations`` study, on uncertainty and the model (the default: K = 256, C3 =
1000, the mean of the shipped model's 3 members). Model paths are relative to the repository root, where the
study runs."""

SAMPLE_ABLATIONS: tuple[Ablation, ...] = (
    Ablation("k64", "K = 64 samples", {"samples": 64}),
    Ablation("k150", "K = 150 samples (the thesis's)", {"samples": 150}),
    Ablation("k1024", "K = 1024 samples", {"samples": 1024}),
    Ablation("k1024-no-overshoot", "K = 1024 with the near-goal overshoot cost C5 off (retuned for large K)",
             {"samples": 1024, "controller_options": {"mppi": {"critics": {"overshoot": {"weight": 0.0}}}}}),
)
"""The variants of the built-in ``ablations-samples`` study: the number of MPPI samples."""

WORST_MEMBER = {"propagation": "each-member", "member_cost": "worst"}
"""The MPPI options of a sample scored by its worst ensemble member (each member rolled out on its own)."""
MEMBER_ABLATIONS: tuple[Ablation, ...] = (
    Ablation("k1024", "K = 1024 samples, scored by the ensemble mean's rollout", {"samples": 1024}),
    Ablation("worst-member", "K = 256, each sample scored by its worst member's rollout (each member on its own)",
             {"controller_options": {"mppi": WORST_MEMBER}}),
    Ablation("k1024-worst-member", "K = 1024, each sample scored by its worst member's rollout",
             {"samples": 1024, "controller_options": {"mppi": WORST_MEMBER}}),
)
"""The variants of the built-in ``ablations-members`` study (issue 37.4): does scoring a sample by its worst member
undo the winner's curse of many samples, so that accuracy no longer falls from K = 256 to 1024?"""

FAMILY_MODEL = "results/objects-context/models/family"
"""One contextual model of 40 random objects (``mobipush collect-family --objects 40 --episodes 30`` with seed 0,
then ``mobipush train --context``; the object's shape, mass and friction are inputs)."""
HEAVY_BOX = "box:mass=8,friction=0.5"
"""Issue 18's heavy box: the thesis box at twice its mass with grippier friction."""
UNSEEN_OBJECTS = ("box:length=0.40,width=0.44,height=0.35,mass=1.5,friction=0.35",
                  "cylinder:radius=0.15,height=0.40,mass=6.0,friction=0.5")
"""A light wide box and a slim heavy cylinder: in no training set (no shipped model, not in the family)."""
CONTEXT_ABLATIONS: tuple[Ablation, ...] = (
    Ablation("family-known", "one model of 40 random objects, told the pushed object's shape, mass and friction",
             {"model": FAMILY_MODEL, "controller_options": {"mppi": {"context": "known"}}}),
    Ablation("family-infer", "the same model told the shape only: mass and friction are inferred online from the "
             "push (from the thesis box's 4 kg and 0.3)",
             {"model": FAMILY_MODEL, "controller_options": {"mppi": {"context": "infer"}}}),
)
"""The variants of the built-in ``objects-context`` study (the default: each object's own model from navigation
data, else the box's)."""


@dataclass(frozen=True)
class AblationStudy:
    """The default suite and one suite per :class:`Ablation`, on the same goals and seeds (MPPI only).

    Args:
        name: the experiment's name (default output folder ``results/<name>``).
        base: the default suite.
        ablations: the variants.
        default_question: what the default is, for the table.
    """

    name: str
    base: SuiteConfig
    ablations: tuple[Ablation, ...] = ABLATIONS
    default_question: str = "K = 256, C3 = 1000, ensemble mean of 3"

    def __post_init__(self) -> None:
        names = [a.name for a in self.ablations]
        if DEFAULT in names or len(set(names)) != len(names):
            raise InputError(f"ablation study {self.name!r}: variant names must be unique and not {DEFAULT!r}: {names}")
        for ablation in self.ablations:
            strays = sorted(set(ablation.changes) - {"samples", "model", "controller_options"})
            if strays:
                raise InputError(f"ablation {ablation.name!r} changes {strays}; it may change samples, model and "
                                 f"controller_options")

    @property
    def members(self) -> tuple[SuiteConfig, ...]:
        """The default suite first, then each variant."""
        return (replace(self.base, name=DEFAULT),
                *(replace(self.base, name=a.name, **a.changes) for a in self.ablations))

    def with_overrides(self, seeds: int | None = None, goals=None, controllers=None,
                       first_seed: int | None = None) -> AblationStudy:
        if controllers is not None and tuple(controllers) != ("mppi",):
            raise InputError(f"the ablation study {self.name!r} runs the MPPI only; --controllers does not apply")
        return replace(self, base=self.base.with_overrides(seeds=seeds, goals=goals, first_seed=first_seed))


BUILTIN_STUDIES: dict[str, AblationStudy] = {
    "ablations": AblationStudy("ablations", SuiteConfig(name="ablations", controllers=("mppi",))),
    "ablations-samples": AblationStudy("ablations-samples", SuiteConfig(name="ablations-samples",
                                                                        controllers=("mppi",)), SAMPLE_ABLATIONS),
    "ablations-members": AblationStudy("ablations-members", SuiteConfig(name="ablations-members",
                                                                        controllers=("mppi",)), MEMBER_ABLATIONS),
    "objects-models": AblationStudy(
        "objects-models", SuiteConfig(name="objects-models", objects=("cylinder", "extra-box"), controllers=("mppi",)),
        (Ablation("navigation-model", "each object's model from navigation data alone (Table B.1's recipe: "
                  "cylinder-sim, extra-box-sim)", {"model": "navigation"}),
         Ablation("box-model", "the box model for every object (the thesis's extra box; our objects suite before)",
                  {"model": "box-sim"})),
        default_question="each object's shipped default model, grown by learning in the loop (cylinder-learned, "
                         "extra-box-learned)"),
    "objects-context": AblationStudy(
        "objects-context", SuiteConfig(name="objects-context", objects=("cylinder", "extra-box", HEAVY_BOX,
                                                                        *UNSEEN_OBJECTS), controllers=("mppi",),
                                         model="navigation"),
        CONTEXT_ABLATIONS, default_question="the object's own model from navigation data, else the box model"),
}
"""``ablations``: the free suite's six goals and 30 seeds, the MPPI with each of :data:`ABLATIONS`;
``ablations-samples``: the same with each of :data:`SAMPLE_ABLATIONS`; ``ablations-members``: with each of
:data:`MEMBER_ABLATIONS` (a sample scored by its worst member, at K = 256 and 1024);
``objects-models``: the cylinder and the extra box (Appendix B) pushed with their learned models, their
navigation-only models and the box model, on the same seeds; ``objects-context``: the Appendix B objects, the
heavy box and two unseen objects pushed with per-object models made from navigation data (as the family's
data is) and with one contextual model of many objects (told the object, or inferring it)."""


def run_study(study: AblationStudy, out: str | Path, workers: int = 1, progress=None, **options) -> list[dict]:
    """Run every variant into ``out/<variant>`` (resumably, as a suite group's members)."""
    return run_group(study, out, workers, progress, **options)


@dataclass
class VariantRow:
    """One variant against the default, over all goals: rates over all episodes, means over the successful ones,
    and paired differences (variant minus default) with 95% bootstrap CIs; the accuracy's Wilcoxon p is
    Holm-corrected over the study."""

    variant: str
    question: str
    object: str
    episodes: int
    success: float
    success_at_0_1: float
    accuracy: float
    time: float
    success_difference: float
    success_ci: tuple[float, float]
    accuracy_difference: float
    accuracy_ci: tuple[float, float]
    accuracy_p: float
    pairs: int


def _labelled(study: AblationStudy, out: Path) -> list[dict]:
    """Every finished record, its ``controller`` field replaced by its variant's name."""
    records = []
    for member in study.members:
        for record in load_records(out / member.name, episode_specs(member)):
            records.append({**record, "controller": member.name})
    return records


def variant_rows(study: AblationStudy, records: Sequence[dict]) -> list[VariantRow]:
    """The comparison table (:class:`VariantRow`, one per variant and object) from :func:`_labelled` records."""
    by_key = {(r["controller"], r["object"], tuple(r["goal"]), r["seed"]): r for r in records}
    tests = {(t.object, t.baseline): t for t in paired_tests(records, "accuracy", reference=DEFAULT)
             if t.goal is None}
    rows = []
    for obj in sorted({r["object"] for r in records}):
        for ablation in study.ablations:
            mine = [r for r in records if r["controller"] == ablation.name and r["object"] == obj]
            if not mine:
                continue
            twins = [(r, by_key.get((DEFAULT, obj, tuple(r["goal"]), r["seed"]))) for r in mine]
            twins = [(r, d) for r, d in twins if d is not None]
            success = np.array([float(r["success"]) - float(d["success"]) for r, d in twins])
            ok = [r for r in mine if r["success"]]
            test = tests.get((obj, ablation.name))
            rows.append(VariantRow(
                variant=ablation.name, question=ablation.question, object=obj, episodes=len(mine),
                success=float(np.mean([r["success"] for r in mine])),
                success_at_0_1=float(np.mean([r["success_at_0_1"] for r in mine])),
                accuracy=float(np.mean([r["accuracy"] for r in ok])) if ok else math.nan,
                time=float(np.mean([r["time"] for r in ok])) if ok else math.nan,
                success_difference=float(success.mean()) if len(success) else math.nan,
                success_ci=paired_bootstrap_ci(success) if len(success) else (math.nan, math.nan),
                # paired_tests' difference is the variant's ("baseline's") minus the default's
                accuracy_difference=test.mean_difference if test else math.nan,
                accuracy_ci=(test.ci_low, test.ci_high) if test else (math.nan, math.nan),
                accuracy_p=test.p_holm if test else math.nan, pairs=test.pairs if test else 0))
    return rows


def _default_row(records: Sequence[dict], obj: str | None = None) -> dict:
    mine = [r for r in records if r["controller"] == DEFAULT and (obj is None or r["object"] == obj)]
    ok = [r for r in mine if r["success"]]
    return {"episodes": len(mine), "success": float(np.mean([r["success"] for r in mine])) if mine else math.nan,
            "success_at_0_1": float(np.mean([r["success_at_0_1"] for r in mine])) if mine else math.nan,
            "accuracy": float(np.mean([r["accuracy"] for r in ok])) if ok else math.nan,
            "time": float(np.mean([r["time"] for r in ok])) if ok else math.nan}


def study_markdown(study: AblationStudy, rows: Sequence[VariantRow], defaults: dict[str, dict],
                   provenance: dict | None) -> str:
    """The summary table: each variant beside the default (per object when there are several), with the paired
    differences."""
    lines = [f"# Ablation study `{study.name}`", "",
             f"The MPPI of the `{study.base.name}` suite with one choice changed at a time; {len(study.base.goals)} "
             f"goals x {study.base.seeds} seeds (from {study.base.first_seed}), the same for every variant. Success "
             "over all episodes, accuracy and time over the successful ones. Differences are variant minus default, "
             "paired on (goal, seed): success over all pairs, accuracy over the pairs where both succeeded (negative: "
             "the variant is more accurate); 95% paired bootstrap CIs; Wilcoxon p Holm-corrected over all the study's "
             "accuracy tests (each goal and pooled).", ""]
    for obj, default in defaults.items():
        if len(defaults) > 1:
            lines += [f"## {obj}", ""]
        lines += ["| variant | what it tests | success | @0.1 m | accuracy [m] | time [s] | success diff [95% CI] "
                  "| accuracy diff [m] [95% CI] | p (Holm) |",
                  "|---|---|---|---|---|---|---|---|---|",
                  f"| {DEFAULT} | {study.default_question} | {default['success']:.3f} | "
                  f"{default['success_at_0_1']:.3f} | {default['accuracy']:.3f} | {default['time']:.1f} | | | |"]
        for r in (r for r in rows if r.object == obj):
            p = "-" if not math.isfinite(r.accuracy_p) else f"{r.accuracy_p:.2g}"
            lines.append(f"| {r.variant} | {r.question} | {r.success:.3f} | {r.success_at_0_1:.3f} | "
                         f"{r.accuracy:.3f} | {r.time:.1f} | {r.success_difference:+.3f} [{r.success_ci[0]:+.3f}, "
                         f"{r.success_ci[1]:+.3f}] | {r.accuracy_difference:+.4f} [{r.accuracy_ci[0]:+.4f}, "
                         f"{r.accuracy_ci[1]:+.4f}] | {p} |")
        lines.append("")
    lines += ["## Provenance", "", describe_provenance(provenance), ""]
    return "\n".join(lines)


def report_study(study: AblationStudy, out: str | Path, figures: bool = True) -> dict:
    """Write ``summary.md`` (the comparison table, then the per-goal tables and paired tests of
    :func:`~mobipush.experiments.report.markdown_report` with the default as reference), ``summary.json``,
    ``ablations.csv`` and ``ablations.png`` into ``out``; return the summary.

    Raises:
        InputError: no finished episodes, or records of more than one provenance.
    """
    out = Path(out)
    records = _labelled(study, out)
    if not records:
        raise InputError(f"{out} holds no finished episodes of the ablation study {study.name!r}")
    provenance = common_provenance(records, str(out))
    rows = variant_rows(study, records)
    objects = sorted({r["object"] for r in records})
    defaults = {obj: _default_row(records, obj) for obj in objects}
    default = _default_row(records) if len(objects) == 1 else defaults
    text = study_markdown(study, rows, defaults, provenance)
    text += "\n" + markdown_report(study.name, records, reference=DEFAULT)
    atomic_write_bytes(out / "summary.md", text.encode())
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=list(VariantRow.__dataclass_fields__))
    writer.writeheader()
    for row in rows:
        writer.writerow(row.__dict__)
    atomic_write_bytes(out / "ablations.csv", buffer.getvalue().encode())
    total = sum(len(episode_specs(m)) for m in study.members)
    summary = {"study": study.name, "episodes": len(records), "complete": len(records) == total,
               "default": default, "variants": [row.__dict__ for row in rows], "provenance": provenance}
    atomic_write_bytes(out / "summary.json", json.dumps(summary, indent=2, default=float).encode())
    if figures and rows:
        plot_ablations(rows, defaults, out / "ablations.png")
    return summary
