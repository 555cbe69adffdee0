"""Train the SAC pushing baseline on ``mobipush/Push-v0`` with Stable-Baselines3 (thesis section 4.2.2).

The thesis trained for one million steps with SB3's default hyperparameters and kept the model with the
highest evaluation reward; so does :func:`train_sac`. A training folder holds:

- ``policy.zip``: the best model so far (by mean evaluation reward), the one to ship and test;
- ``policy.json``: settings, timings and the best evaluation's reward and success rate;
- ``checkpoint/``: the latest model and replay buffer, from which a rerun resumes;
- ``evaluations.npz``: SB3's evaluation log, the learning curve (kept across resumes: a run continued in
  pieces has one curve).

Hyperparameters default to SB3's (the thesis's choice); :attr:`SACTrainConfig.hyperparameters` overrides
any of :data:`SAC_HYPERPARAMETERS` (``benchmarks/tune_sac.py`` searches them with optuna).
"""

from __future__ import annotations

import json
import math
import shutil
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from mobipush.control.sac import POLICY_FILE, POLICY_INFO_FILE
from mobipush.core.io import atomic_write_bytes
from mobipush.envs.push_env import THESIS_GOALS, PushEnv, PushEnvConfig
from mobipush.errors import InputError
from mobipush.world import Scenario

CHECKPOINT_DIR = "checkpoint"
EVALUATIONS_FILE = "evaluations.npz"
SAC_HYPERPARAMETERS: dict[str, tuple[type, float, float]] = {
    "learning_rate": (float, 1e-6, 1.0),
    "batch_size": (int, 8, 4096),
    "buffer_size": (int, 1_000, 10_000_000),
    "learning_starts": (int, 0, 1_000_000),
    "tau": (float, 1e-4, 1.0),
    "gamma": (float, 0.5, 0.9999),
    "train_freq": (int, 1, 1_000),
    "gradient_steps": (int, 1, 1_000),
    "width": (int, 16, 1024),
    "layers": (int, 1, 8),
}
"""The SAC settings a run may change: name -> (type, lowest, highest). ``width`` and ``layers`` shape the actor
and critic networks (SB3's default: 2 layers of 256); the rest are SB3 SAC arguments."""
TRAINING_MAX_STEPS = 300
"""Episode length while training [steps of 0.1 s]: the 30 s of the episode protocol. The thesis's 120
steps (eq 4.33) are too short at our 0.1 s control period to reach (5.5, 2) at 0.5 m/s."""


@dataclass(frozen=True)
class SACTrainConfig:
    """Settings of :func:`train_sac` (SB3 SAC hyperparameters stay at their defaults, as in the thesis).

    Args:
        timesteps: total environment steps (the thesis: 1,000,000).
        seed: seeds SB3, the training env and the evaluation env.
        goals: training goals (the six of Figure 4.6).
        obj: object spec of the training world.
        limits: limit profile name.
        max_steps: episode length in steps.
        eval_freq: evaluate every this many steps.
        eval_episodes: episodes per evaluation.
        checkpoint_freq: save the resumable checkpoint every this many steps.
        device: torch device for SB3.
        hyperparameters: overrides of SB3's SAC defaults, names and ranges in :data:`SAC_HYPERPARAMETERS`
            (empty: the defaults, as in the thesis).
    """

    timesteps: int = 1_000_000
    seed: int = 0
    goals: tuple[tuple[float, float], ...] = THESIS_GOALS
    obj: str = "box"
    limits: str = "sim"
    max_steps: int = TRAINING_MAX_STEPS
    eval_freq: int = 10_000
    eval_episodes: int = 12
    checkpoint_freq: int = 20_000
    device: str = "cpu"
    hyperparameters: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name, value in self.hyperparameters.items():
            if name not in SAC_HYPERPARAMETERS:
                raise InputError(f"SAC hyperparameter {name!r} is not one of {', '.join(SAC_HYPERPARAMETERS)}")
            kind, low, high = SAC_HYPERPARAMETERS[name]
            if isinstance(value, bool) or not isinstance(value, (int, float)) or (kind is int and value != int(value)):
                wanted = "an integer" if kind is int else "a number"
                raise InputError(f"SAC hyperparameter {name}={value!r} must be {wanted}")
            if not (math.isfinite(value) and low <= value <= high):
                raise InputError(f"SAC hyperparameter {name}={value!r} is outside [{low:g}, {high:g}]")
        for name in ("timesteps", "max_steps", "eval_freq", "eval_episodes", "checkpoint_freq"):
            if int(getattr(self, name)) <= 0:
                raise InputError(f"SAC training {name}={getattr(self, name)} must be positive")
        if not self.goals:
            raise InputError("SAC training needs at least one goal")

    def make_env(self, seed_offset: int = 0) -> PushEnv:
        """A training (offset 0) or evaluation (offset 1) environment."""
        scenario = Scenario(obj=self.obj, limits=self.limits, seed=self.seed + seed_offset)
        return PushEnv(scenario, PushEnvConfig(goals=tuple(self.goals), max_steps=self.max_steps))

    def sac_arguments(self) -> dict:
        """Keyword arguments for SB3's ``SAC`` beyond the defaults (``policy_kwargs`` for width and layers)."""
        args = {name: SAC_HYPERPARAMETERS[name][0](value) for name, value in self.hyperparameters.items()
                if name not in ("width", "layers")}
        if "width" in self.hyperparameters or "layers" in self.hyperparameters:
            width, layers = int(self.hyperparameters.get("width", 256)), int(self.hyperparameters.get("layers", 2))
            args["policy_kwargs"] = {"net_arch": [width] * layers}
        return args

    def settings(self) -> dict:
        """What must match for a run to resume (not the step budget or the device); ``hyperparameters`` only
        when set, so a default run's settings read as they always have."""
        settings = {k: v for k, v in asdict(self).items() if k not in ("timesteps", "device", "hyperparameters")}
        settings["goals"] = [list(g) for g in self.goals]
        if self.hyperparameters:
            settings["hyperparameters"] = dict(sorted(self.hyperparameters.items()))
        return settings


@dataclass
class SACTrainResult:
    """What :func:`train_sac` did."""

    timesteps: int
    seconds: float
    best_mean_reward: float
    best_success_rate: float
    interrupted: bool


def parse_hyperparameters(items: list[str]) -> dict:
    """``["learning_rate=3e-4", "batch_size=512"]`` -> ``{"learning_rate": 0.0003, "batch_size": 512}`` (types by
    :data:`SAC_HYPERPARAMETERS`; :class:`SACTrainConfig` checks the ranges).

    Raises:
        InputError: an item is not ``NAME=VALUE``, names no known setting, or its value does not parse.
    """
    out: dict = {}
    for item in items:
        name, sep, text = item.partition("=")
        name = name.strip()
        if not sep or name not in SAC_HYPERPARAMETERS:
            raise InputError(f"--hyper {item!r}: expected NAME=VALUE with NAME one of {', '.join(SAC_HYPERPARAMETERS)}")
        kind = SAC_HYPERPARAMETERS[name][0]
        try:
            value = float(text)
            out[name] = int(value) if kind is int and value == int(value) else value
        except ValueError:
            raise InputError(f"--hyper {item!r}: {text!r} is not a number") from None
    return out


def _make_callbacks(config: SACTrainConfig, out: Path, start_best: float, progress, resumed_at: int,
                    on_checkpoint=None):
    from stable_baselines3.common.callbacks import BaseCallback, CallbackList, EvalCallback
    from stable_baselines3.common.monitor import Monitor

    class Checkpoint(BaseCallback):
        """Latest model + replay buffer every ``checkpoint_freq`` steps, and progress reports."""

        def _on_step(self) -> bool:
            if self.num_timesteps % config.checkpoint_freq == 0:
                save_checkpoint(self.model, out)
                if on_checkpoint is not None:
                    on_checkpoint(int(self.num_timesteps))
            if progress is not None and self.num_timesteps % 1000 == 0:
                progress(self.num_timesteps, config.timesteps, evaluation.best_mean_reward)
            return True

    class KeepBest(BaseCallback):
        """After a new best evaluation: copy it to policy.zip and record it in policy.json."""

        def _on_step(self) -> bool:
            rate = float(np.mean(evaluation._is_success_buffer)) if evaluation._is_success_buffer else 0.0
            info = read_info(out)
            info.update(best_mean_reward=float(evaluation.best_mean_reward), best_success_rate=rate,
                        best_at_timestep=int(self.num_timesteps))
            best = out / "best_model.zip"
            if best.is_file():
                shutil.move(best, out / POLICY_FILE)
            atomic_write_bytes(out / POLICY_INFO_FILE, json.dumps(info, indent=2).encode())
            return True

    eval_env = Monitor(config.make_env(seed_offset=1))
    evaluation = EvalCallback(eval_env, n_eval_episodes=config.eval_episodes, eval_freq=config.eval_freq,
                              best_model_save_path=str(out), log_path=str(out), deterministic=True,
                              callback_on_new_best=KeepBest(), verbose=0)
    evaluation.best_mean_reward = start_best
    # EvalCallback evaluates every eval_freq of its own calls; one call per step (one env), so starting the count
    # at the resumed step keeps a resumed run's evaluations at multiples of eval_freq (a run stopped with Ctrl-C
    # between two checkpoints resumes off that grid)
    evaluation.n_calls = resumed_at
    _restore_evaluation_log(evaluation, out / EVALUATIONS_FILE, resumed_at)
    return CallbackList([evaluation, Checkpoint()])


def _restore_evaluation_log(evaluation, file: Path, resumed_at: int) -> None:
    """Seed an EvalCallback's log with the earlier pieces', so the log it rewrites keeps the whole run. Only the
    evaluations up to ``resumed_at`` (the checkpoint's step) are kept: later ones belong to steps that a killed
    piece ran past its last checkpoint, which the resumed run trains (and evaluates) again."""
    if not file.is_file():
        return
    log = read_learning_curve(file)
    kept = log["timesteps"] <= resumed_at
    log = {name: values[kept] for name, values in log.items()}
    evaluation.evaluations_timesteps = [int(t) for t in log["timesteps"]]
    evaluation.evaluations_results = [list(r) for r in log["results"]]
    evaluation.evaluations_length = [list(r) for r in log["ep_lengths"]]
    if "successes" in log:
        evaluation.evaluations_successes = [list(r) for r in log["successes"]]


def read_learning_curve(file: str | Path) -> dict[str, np.ndarray]:
    """A training folder's (or file's) ``evaluations.npz``: ``timesteps (E,)``, ``results (E, n)`` (episode
    rewards), ``ep_lengths (E, n)`` and, when recorded, ``successes (E, n)``.

    Raises:
        InputError: the file is missing or is not such a log (it names the file).
    """
    file = Path(file)
    if file.is_dir():
        file = file / EVALUATIONS_FILE
    try:
        with np.load(file) as data:
            log = {name: np.asarray(data[name]) for name in data.files}
    except (OSError, ValueError, EOFError) as error:
        raise InputError(f"SAC learning curve {file} cannot be read: {error}") from None
    if not {"timesteps", "results", "ep_lengths"} <= set(log) or len(log["timesteps"]) != len(log["results"]):
        raise InputError(f"SAC learning curve {file} lacks timesteps/results/ep_lengths of equal length")
    return log


def _with_piece(pieces: list[dict], piece: dict) -> list[dict]:
    """``pieces`` with ``piece`` in place of an earlier record of the same piece (same ``from``); steps before
    it that no piece accounts for (a run killed between a checkpoint and its record, or from before pieces
    were recorded) become a ``not recorded`` piece."""
    kept = [p for p in pieces if p["from"] != piece["from"]]
    covered = kept[-1]["to"] if kept else 0
    if covered < piece["from"]:
        kept.append({"from": covered, "to": piece["from"], "git_commit": None, "note": "not recorded"})
    return [*kept, piece]


def _with_totals(info: dict) -> dict:
    """``info`` with ``train_seconds`` and ``steps_per_second`` over the pieces whose seconds were recorded."""
    timed = [p for p in info.get("pieces", []) if "seconds" in p]
    seconds = sum(p["seconds"] for p in timed)
    steps = sum(p["to"] - p["from"] for p in timed)
    return {**info, "train_seconds": round(seconds, 1), "steps_per_second": round(steps / max(seconds, 1e-9), 1)}


def save_checkpoint(model, out: Path) -> None:
    """Write the model and replay buffer to ``out/checkpoint`` through a temporary folder."""
    final, tmp = out / CHECKPOINT_DIR, out / (CHECKPOINT_DIR + ".tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    model.save(tmp / "model.zip")
    model.save_replay_buffer(tmp / "replay_buffer.pkl")
    (tmp / "state.json").write_text(json.dumps({"timesteps": int(model.num_timesteps)}))
    old = out / (CHECKPOINT_DIR + ".old")
    shutil.rmtree(old, ignore_errors=True)
    if final.exists():
        final.rename(old)
    tmp.rename(final)
    shutil.rmtree(old, ignore_errors=True)


def read_info(out: Path) -> dict:
    """The training folder's ``policy.json`` (``{}`` before the first write)."""
    file = out / POLICY_INFO_FILE
    return json.loads(file.read_text()) if file.is_file() else {}


def train_sac(config: SACTrainConfig, out: str | Path, resume: bool = True,
              progress: Callable[[int, int, float], None] | None = None) -> SACTrainResult:
    """Train (or resume training) a SAC pushing policy into ``out``.

    Args:
        config: :class:`SACTrainConfig`.
        out: the training folder (see the module docstring).
        resume: continue from ``out/checkpoint`` when it exists and its settings match.
        progress: called as ``progress(timesteps_done, timesteps_total, best_mean_reward)``.

    An interrupt (Ctrl-C) saves a checkpoint first, so a rerun continues where it stopped.
    """
    import torch
    from stable_baselines3 import SAC
    from stable_baselines3.common.logger import configure

    from mobipush.core.source import source_commit

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    settings = config.settings()
    info = read_info(out)
    checkpoint = out / CHECKPOINT_DIR
    if resume and checkpoint.is_dir() and info.get("settings") not in (None, settings):
        raise InputError(f"{out} holds a training run with other settings; use another --out or --fresh")
    env = config.make_env()
    start_best = -np.inf
    if resume and (checkpoint / "model.zip").is_file():
        model = SAC.load(checkpoint / "model.zip", env=env, device=config.device)
        model.load_replay_buffer(checkpoint / "replay_buffer.pkl")
        start_best = float(info.get("best_mean_reward", -np.inf))
    else:
        shutil.rmtree(checkpoint, ignore_errors=True)
        model = SAC("MlpPolicy", env, seed=config.seed, device=config.device, verbose=0, **config.sac_arguments())
        info = {}
        (out / EVALUATIONS_FILE).unlink(missing_ok=True)
    # no logger outputs (the learning curve is evaluations.npz); without one SB3 makes an empty temp folder per run
    model.set_logger(configure(str(out), format_strings=[]))
    info.update(settings=settings, observation="Table 4.1", action_type="acceleration",
                algorithm="SAC (stable-baselines3 defaults)" if not config.hyperparameters else
                "SAC (stable-baselines3, hyperparameters in settings)")
    atomic_write_bytes(out / POLICY_INFO_FILE, json.dumps(info, indent=2).encode())
    remaining = config.timesteps - int(model.num_timesteps)
    first_step = int(model.num_timesteps)
    started, interrupted = time.monotonic(), False
    commit, dirty = source_commit()

    def record_piece(to: int, finished: bool) -> None:
        """This piece's steps and seconds into policy.json: at every checkpoint (so a killed run keeps what its
        checkpoint holds) and at the end."""
        piece = {"from": first_step, "to": to, "seconds": round(time.monotonic() - started, 1), "git_commit": commit,
                 "git_dirty": dirty, "torch_threads": torch.get_num_threads(),
                 "interrupted": interrupted if finished else None}
        info = read_info(out)
        info.update(timesteps=to, pieces=_with_piece(info.get("pieces", []), piece))
        atomic_write_bytes(out / POLICY_INFO_FILE, json.dumps(_with_totals(info), indent=2).encode())

    callbacks = _make_callbacks(config, out, start_best, progress, resumed_at=first_step,
                                on_checkpoint=lambda steps: record_piece(steps, finished=False))
    try:
        if remaining > 0:
            model.learn(remaining, callback=callbacks, reset_num_timesteps=False)
    except KeyboardInterrupt:
        interrupted = True
    save_checkpoint(model, out)
    if int(model.num_timesteps) > first_step:
        record_piece(int(model.num_timesteps), finished=True)
    info = read_info(out)
    seconds = float(info.get("train_seconds", 0.0))
    if not (out / POLICY_FILE).is_file():  # no evaluation ran yet: keep the latest model
        model.save(out / POLICY_FILE)
    atomic_write_bytes(out / POLICY_INFO_FILE, json.dumps(info, indent=2).encode())
    return SACTrainResult(timesteps=int(model.num_timesteps), seconds=seconds,
                          best_mean_reward=float(info.get("best_mean_reward", float("nan"))),
                          best_success_rate=float(info.get("best_success_rate", float("nan"))),
                          interrupted=interrupted)
