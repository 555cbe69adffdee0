"""``mobipush learn``: iterative data collection with the controller (thesis section 6.2, future work).

Round 0 collects ``start_episodes`` with the navigation policy (the thesis's data, section 3.3.1) and trains a
model from scratch. Each later round collects ``episodes_per_round`` more with the MPPI pushing to random goals
with the previous round's model, merges every round's data, and retrains from the previous model (a warm
start, fewer epochs). After each round the model is evaluated on data and in the loop:

- the 20-step position and angle error on a fixed held-out dataset (``test/``: navigation episodes from
  another seed, collected once), the same for every round;
- the MPPI with that model on fixed goals and seeds under the episode protocol: success and accuracy.

Output folder::

    DIR/test/                      held-out navigation data (the 20-step error)
    DIR/rounds/<r>/data/           the episodes collected in round r
    DIR/rounds/<r>/dataset/        every round's data up to r, merged (manifest ``parts``: where each came from)
    DIR/rounds/<r>/model/          the model trained after round r
    DIR/rounds/<r>/round.json      the round's figures, timings and provenance (written last: a round is done)
    DIR/curve.json                 every finished round, in order

A rerun of the same command continues after the last finished round (an interrupted round starts over; its
collection resumes), and refuses a folder made with other settings.
"""

from __future__ import annotations

import json
import math
import shutil
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from mobipush.collection.collect import CollectionConfig, collect
from mobipush.core.episode import THESIS_GOALS
from mobipush.core.io import atomic_write_bytes, folder_digest
from mobipush.core.parallel import parallel_map
from mobipush.core.source import source_commit
from mobipush.data import Dataset
from mobipush.data.dataset import merge_datasets
from mobipush.errors import InputError
from mobipush.experiments.episode import run_episode
from mobipush.models.ensemble import EnsembleConfig
from mobipush.models.evaluation import evaluate
from mobipush.models.features import load_transitions
from mobipush.models.training import TrainConfig
from mobipush.models.workflow import train_model
from mobipush.registry import ControllerRequest, default_registry
from mobipush.world import Scenario

SETTINGS_FILE = "learn.json"
ROUND_FILE = "round.json"
CURVE_FILE = "curve.json"
TEST_SEED_OFFSET = 10_000
"""The held-out data's collection seed is the loop's seed plus this."""
EVALUATION_FIRST_SEED = 5_000
"""Closed-loop evaluation seeds start here (away from the suites' 10000 on and the tuning seeds 3000 on)."""


@dataclass(frozen=True)
class LearnConfig:
    """Settings of :func:`learn`.

    Args:
        obj: object spec.
        rounds: rounds in all, round 0 included.
        start_episodes: navigation episodes of round 0.
        episodes_per_round: MPPI episodes of each later round.
        test_episodes: navigation episodes of the held-out data.
        eval_goals: goals of the closed-loop evaluation.
        eval_seeds: seeds per goal of the closed-loop evaluation (from :data:`EVALUATION_FIRST_SEED`).
        members, layers, width: the ensemble (Table 5.1: 3 x 4 x 128).
        epochs: training epochs of round 0 (early stopping on validation).
        warm_epochs: epochs of each warm-started retraining.
        samples: MPPI samples K (None: the tuned default) in collection and evaluation.
        seed: seeds collection (round r collects with ``seed + r``), training and nothing else.
        limits: limit profile.
        robot: robot spec (:mod:`mobipush.spec.robots`): collection, model and evaluation are for that robot.
    """

    obj: str = "box"
    rounds: int = 3
    start_episodes: int = 200
    episodes_per_round: int = 100
    test_episodes: int = 60
    eval_goals: tuple[tuple[float, float], ...] = THESIS_GOALS
    eval_seeds: int = 3
    members: int = 3
    layers: int = 4
    width: int = 128
    epochs: int = 300
    warm_epochs: int = 100
    samples: int | None = None
    seed: int = 0
    limits: str = "sim"
    robot: str = "husky"

    def __post_init__(self) -> None:
        for name in ("rounds", "start_episodes", "episodes_per_round", "test_episodes", "eval_seeds", "members",
                     "layers", "width", "epochs", "warm_epochs"):
            value = getattr(self, name)
            if not (isinstance(value, int) and value >= 1):
                raise InputError(f"learn {name}={value!r} must be a positive integer")
        if self.samples is not None and not (isinstance(self.samples, int) and self.samples >= 1):
            raise InputError(f"learn samples={self.samples!r} must be a positive integer")
        if not self.eval_goals:
            raise InputError("learn needs at least one evaluation goal")
        Scenario(obj=self.obj, limits=self.limits, robot=self.robot)  # validates all three

    def settings(self) -> dict:
        """What must match for a rerun to continue a folder (the number of rounds may grow)."""
        data = asdict(self)
        data.pop("rounds")
        data["eval_goals"] = [list(g) for g in self.eval_goals]
        return data


@dataclass
class RoundResult:
    """One finished round: data so far, model error on the held-out data, closed-loop figures, timings."""

    round: int
    episodes: int
    samples: int
    position_error_mm: float
    angle_error_deg: float
    success: float
    accuracy: float
    collect_seconds: float
    train_seconds: float
    evaluate_seconds: float
    model_sha256: str
    git_commit: str | None = None

    @property
    def seconds(self) -> float:
        return self.collect_seconds + self.train_seconds + self.evaluate_seconds


def _collection(config: LearnConfig, round_: int, model: Path | None) -> CollectionConfig:
    if round_ == 0:
        return CollectionConfig(episodes=config.start_episodes, seed=config.seed, obj=config.obj,
                                limits=config.limits, robot=config.robot)
    return CollectionConfig(episodes=config.episodes_per_round, seed=config.seed + round_, obj=config.obj,
                            limits=config.limits, robot=config.robot, policy="controller:mppi", model=str(model))


def _evaluate_one(task: tuple[LearnConfig, str, tuple[float, float], int]) -> tuple[bool, float]:
    """One closed-loop evaluation episode (in a worker process): (success, accuracy)."""
    import torch

    config, model, goal, seed = task
    torch.set_num_threads(1)
    request = ControllerRequest(limits=config.limits, obj=config.obj, robot=config.robot, seed=seed, model=model,
                                samples=config.samples)
    controller = default_registry().build("mppi", request)
    result = run_episode(controller, goal, seed, Scenario(obj=config.obj, limits=config.limits, robot=config.robot),
                         name="mppi")
    return bool(result.success), float(result.accuracy)


def evaluate_in_loop(config: LearnConfig, model: Path, workers: int = 1) -> tuple[float, float]:
    """The MPPI with ``model`` on every evaluation goal x seed under the episode protocol: (success rate, mean
    accuracy over the successful episodes [m], NaN if none)."""
    tasks = [(config, str(model), tuple(goal), seed) for goal in config.eval_goals
             for seed in range(EVALUATION_FIRST_SEED, EVALUATION_FIRST_SEED + config.eval_seeds)]
    if workers <= 1:
        outcomes = [_evaluate_one(task) for task in tasks]
    else:
        outcomes = []
        parallel_map(_evaluate_one, tasks, workers, lambda _task, result: outcomes.append(result))
    ok = [accuracy for success, accuracy in outcomes if success]
    return float(np.mean([success for success, _ in outcomes])), float(np.mean(ok)) if ok else math.nan


def _check_settings(out: Path, config: LearnConfig) -> None:
    file = out / SETTINGS_FILE
    if file.is_file():
        saved = json.loads(file.read_text())
        saved.setdefault("robot", "husky")  # runs from before robot specs were the Husky's
        if saved != config.settings():
            changed = sorted(k for k in set(saved) | set(config.settings()) if saved.get(k) != config.settings().get(k))
            raise InputError(f"{out} holds a learning run with other settings ({', '.join(changed)}); use another "
                             "--out")
    else:
        out.mkdir(parents=True, exist_ok=True)
        atomic_write_bytes(file, json.dumps(config.settings(), indent=2).encode())


def finished_rounds(out: str | Path) -> list[RoundResult]:
    """The rounds of ``out`` that have their ``round.json``, in order (stopping at the first missing one)."""
    rounds = []
    for r in range(10_000):
        file = Path(out) / "rounds" / str(r) / ROUND_FILE
        if not file.is_file():
            break
        rounds.append(RoundResult(**json.loads(file.read_text())))
    return rounds


def learn(config: LearnConfig, out: str | Path, workers: int = 1,
          progress: Callable[[str], None] | None = None) -> list[RoundResult]:
    """Run (or continue) the learning loop into ``out``; returns every finished round.

    ``progress(message)`` is told what each step is doing (the CLI prints it).
    """
    out = Path(out)
    _check_settings(out, config)
    say = progress or (lambda message: None)
    test_dir = out / "test"
    if not (test_dir / "manifest.json").is_file() or not Dataset.open(test_dir).manifest.get("complete"):
        say(f"collecting {config.test_episodes} held-out navigation episodes")
        collect(CollectionConfig(episodes=config.test_episodes, seed=config.seed + TEST_SEED_OFFSET, obj=config.obj,
                                 limits=config.limits, robot=config.robot), test_dir, workers=workers, resume=True)
    test = Dataset.open(test_dir)
    test_transitions = load_transitions(test, test.episodes)
    done = finished_rounds(out)
    commit = source_commit()[0]
    for r in range(len(done), config.rounds):
        folder = out / "rounds" / str(r)
        previous = out / "rounds" / str(r - 1) / "model" if r > 0 else None
        started = time.monotonic()
        say(f"round {r}: collecting")
        collect(_collection(config, r, previous), folder / "data", workers=workers, resume=True)
        merge_datasets([out / "rounds" / str(i) / "data" for i in range(r + 1)], folder / "dataset",
                       rounds=r + 1)
        collected = time.monotonic()
        say(f"round {r}: training")
        shutil.rmtree(folder / "model", ignore_errors=True)
        train = TrainConfig(epochs=config.epochs if r == 0 else config.warm_epochs, seed=config.seed)
        model, result, _ = train_model(folder / "dataset", folder / "model", "pe-ensemble",
                                       EnsembleConfig(members=config.members, layers=config.layers,
                                                      width=config.width), train, initial=previous)
        if result is not None and result.interrupted:
            raise KeyboardInterrupt
        trained = time.monotonic()
        say(f"round {r}: evaluating")
        errors = evaluate(model, test_transitions, 20, "pe-ensemble")
        success, accuracy = evaluate_in_loop(config, folder / "model", workers)
        data = Dataset.open(folder / "dataset")
        finished = RoundResult(round=r, episodes=len(data.episodes), samples=data.num_rows,
                               position_error_mm=float(errors.position_error_mm[-1]),
                               angle_error_deg=float(errors.angle_error_deg[-1]), success=success, accuracy=accuracy,
                               collect_seconds=round(collected - started, 1), train_seconds=round(trained - collected, 1),
                               evaluate_seconds=round(time.monotonic() - trained, 1),
                               model_sha256=folder_digest(folder / "model"), git_commit=commit)
        atomic_write_bytes(folder / ROUND_FILE, json.dumps(asdict(finished), indent=2).encode())
        done.append(finished)
        atomic_write_bytes(out / CURVE_FILE, json.dumps([asdict(d) for d in done], indent=2).encode())
        say(f"round {r}: {finished.samples} samples, 20-step error {finished.position_error_mm:.1f} mm, success "
            f"{finished.success:.2f}, accuracy {finished.accuracy:.3f} m, {finished.seconds:.0f} s")
    return done
