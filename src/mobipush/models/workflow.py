"""End-to-end model workflows behind the CLI: train, evaluate, compare architectures, search hyperparameters."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np
import torch

from mobipush.core.io import atomic_write_bytes, folder_digest
from mobipush.data import Dataset, manifest_hash
from mobipush.data.family import family_datasets
from mobipush.errors import InputError
from mobipush.models import zoo
from mobipush.models.checkpoint import load, save
from mobipush.models.context import CONTEXT_FEATURES, condition, contextual_config, object_context, with_context
from mobipush.models.ensemble import EnsembleConfig, GaussianEnsemble
from mobipush.models.evaluation import Evaluation, evaluate
from mobipush.models.features import Transitions, load_transitions
from mobipush.models.training import TrainConfig, TrainResult, fit


@dataclass(frozen=True)
class SplitData:
    train: Transitions
    validation: Transitions
    test: Transitions


def split_data(dataset: Dataset, split_seed: int = 0) -> SplitData:
    """Preprocessed transitions of the 70/10/20 episode split."""
    split = dataset.split(split_seed)
    return SplitData(*(load_transitions(dataset, ids) for ids in (split.train, split.validation, split.test)))


def train_model(data_dir: str | Path, out: str | Path, architecture: str = "pe-ensemble",
                ensemble: EnsembleConfig | None = None, train: TrainConfig | None = None, split_seed: int = 0,
                horizon: int = 20, progress=None, initial: str | Path | None = None,
                ) -> tuple[object, TrainResult, Evaluation | None]:
    """Train one architecture on the train split, early-stop on validation, evaluate on test, save.

    ``initial``: a checkpoint to start from (a warm start, with its normalisation kept) instead of fresh
    weights; ``ensemble`` is then ignored.
    """
    dataset = Dataset.open(data_dir)
    data = split_data(dataset, split_seed)
    config = zoo.train_config(architecture, train)
    if initial is not None:
        model = load(initial)  # loaded for inference: parameters frozen
        if not hasattr(model, "member_state"):
            raise InputError(f"cannot warm-start from {initial}: a {type(model).__name__} is not trainable")
        for parameter in model.parameters():
            parameter.requires_grad_(True)
    else:
        torch.manual_seed(config.seed)  # the initial weights: torch seeds itself at random in each new process
        model = zoo.build(architecture, dataset.manifest, ensemble)
    result = None
    if architecture != "analytical":
        result = fit(model, data.train, data.validation, config, progress=progress,
                     keep_normalisation=initial is not None)
    # interrupted: keep the best weights so far, without spending time on the test evaluation
    metrics = None if result is not None and result.interrupted else evaluate(model, data.test, horizon, architecture)
    # every architecture leaves a checkpoint (the analytical one: its parameters in config.json)
    save(model, out, metadata={
        "architecture": architecture, "data": str(data_dir), "data_manifest_sha256": manifest_hash(data_dir),
        "split_seed": split_seed, "train": config.to_dict(),
        "training": asdict(result) | {"history": result.history[-5:]} if result is not None else None,
        "test": metrics.to_dict() if metrics is not None else None, "interrupted": metrics is None,
        "frames": "inputs eq 3.9 in the object frame; targets the object-frame change",
        "object": dataset.manifest["object"], "robot": dataset.manifest.get("robot"),
        "limits": dataset.manifest.get("limits"),
        **({"warm_start": {"from": str(initial), "sha256": folder_digest(Path(initial))}} if initial else {}),
    })
    return model, result, metrics


def _concat(parts: list[Transitions]) -> Transitions:
    return Transitions(*(np.concatenate(arrays) for arrays in zip(*parts)))


def train_contextual_model(data_dirs: list[str | Path], out: str | Path, ensemble: EnsembleConfig | None = None,
                           train: TrainConfig | None = None, split_seed: int = 0, horizon: int = 20,
                           progress=None) -> tuple[GaussianEnsemble, TrainResult, dict[str, Evaluation]]:
    """One probabilistic ensemble for many objects (:mod:`mobipush.models.context`): each dataset's 70/10/20
    episode split, its transitions with its object's context appended; trained on all training splits together,
    early-stopped on all validation splits, evaluated per dataset on its test split (conditioned on its
    object). ``data_dirs`` may name family folders (:func:`~mobipush.data.family.family_datasets`).

    Returns:
        The model, the training result and the test metrics by dataset folder.
    """
    folders = [d for directory in data_dirs for d in family_datasets(directory)]
    if not folders:
        raise InputError("a contextual model needs at least one dataset")
    parts: dict[str, list[Transitions]] = {"train": [], "validation": [], "test": []}
    contexts, sources = [], []
    for folder in folders:
        dataset = Dataset.open(folder)
        context = object_context(dataset.manifest["object"])
        data = split_data(dataset, split_seed)
        parts["train"].append(with_context(data.train, context))
        parts["validation"].append(with_context(data.validation, context))
        parts["test"].append(data.test)
        contexts.append(context)
        sources.append({"data": str(folder), "manifest_sha256": manifest_hash(folder),
                        "object": dataset.manifest["object"]})
    torch.manual_seed((train or TrainConfig()).seed)  # the initial weights (as train_model)
    model = GaussianEnsemble(contextual_config(ensemble))
    result = fit(model, _concat(parts["train"]), _concat(parts["validation"]), train or TrainConfig(),
                 progress=progress)
    metrics: dict[str, Evaluation] = {}
    if not result.interrupted:
        for folder, context, test in zip(folders, contexts, parts["test"]):
            try:
                metrics[str(folder)] = evaluate(condition(model, context), test, horizon, "contextual")
            except InputError:  # a small dataset may have no window of ``horizon`` steps in its test split
                continue
    errors = [m.position_error_mm[-1] for m in metrics.values()]
    save(model, out, metadata={
        "architecture": "contextual-pe-ensemble", "context_features": list(CONTEXT_FEATURES), "datasets": sources,
        "split_seed": split_seed, "train": (train or TrainConfig()).to_dict(),
        "training": asdict(result) | {"history": result.history[-5:]},
        "test": {"position_error_mm_at_horizon_mean": float(np.mean(errors)) if errors else None,
                 "by_dataset": {k: {"position_error_mm": m.position_error_mm[-1], "angle_error_deg":
                                    m.angle_error_deg[-1], "nll": m.nll} for k, m in metrics.items()}},
        "frames": "inputs eq 3.9 in the object frame, then the object context; targets the object-frame change",
    })
    return model, result, metrics


def evaluate_model(model, data_dir: str | Path, horizon: int = 20, split_seed: int | None = None) -> Evaluation:
    """Evaluate on the test split (the model's own split seed when it was trained on this dataset)."""
    dataset = Dataset.open(data_dir)
    meta = getattr(model, "metadata", {}) or {}
    if split_seed is None:
        same = meta.get("data_manifest_sha256") == manifest_hash(data_dir)
        split_seed = int(meta.get("split_seed", 0)) if same else 0
    test = load_transitions(dataset, dataset.split(split_seed).test)
    return evaluate(model, test, horizon, meta.get("architecture", getattr(model, "kind", "model")))


def compare_models(data_dir: str | Path, out: str | Path, architectures=tuple(zoo.ARCHITECTURES),
                   train: TrainConfig | None = None, horizon: int = 20, progress=None) -> list[Evaluation]:
    """Appendix A: train and evaluate every architecture on one dataset; resumable per architecture."""
    out = Path(out)
    Dataset.open(data_dir)  # a missing or corrupt dataset is refused before anything is written
    out.mkdir(parents=True, exist_ok=True)
    results = []
    for name in architectures:
        done = out / f"{name}.json"
        if done.is_file():
            results.append(Evaluation(**json.loads(done.read_text())))
            continue
        _, _, metrics = train_model(data_dir, out / "models" / name, name, train=train, horizon=horizon,
                                    progress=(lambda e, v, n=name: progress(n, e, v)) if progress else None)
        if metrics is None:  # interrupted: this architecture is not finished; a rerun trains it again
            raise KeyboardInterrupt
        atomic_write_bytes(done, json.dumps(metrics.to_dict(), indent=2).encode())
        results.append(metrics)
    return results


def comparison_table(results: list[Evaluation]) -> str:
    """Markdown table of Appendix A: 20-step errors, NLL, coverage and inference time per architecture."""
    lines = [
        f"| model | {results[0].horizon}-step position error [mm] | angle error [deg] | NLL | 95% coverage | "
        f"inference [ms / {results[0].inference_batch}] |",
        "|---|---|---|---|---|---|",
    ]
    for r in results:
        nll = "-" if r.nll is None else f"{r.nll:.2f}"  # noqa: E501
        cov = "-" if r.coverage is None else f"{r.coverage:.2f}"
        lines.append(f"| {r.model} | {r.position_error_mm[-1]:.1f} +- {r.position_error_std_mm[-1]:.1f} | "
                     f"{r.angle_error_deg[-1]:.2f} +- {r.angle_error_std_deg[-1]:.2f} | {nll} | {cov} | "
                     f"{r.inference_ms_per_batch:.2f} |")
    return "\n".join(lines) + "\n"


# Table 3.2, searched one parameter at a time in this order (section 3.4)
SEARCH_SPACE: dict[str, list] = {
    "width": [128, 256],
    "batch_size": [32, 64],
    "lr": [1e-4, 5e-4],
    "layers": [3, 4],
    "members": [3, 6, 12],
    "activation": ["relu", "sigmoid"],
}
DEFAULTS = {"width": 128, "batch_size": 64, "lr": 5e-4, "layers": 4, "members": 3, "activation": "relu"}


def _configs(params: dict, base_train: TrainConfig) -> tuple[EnsembleConfig, TrainConfig]:
    ens = EnsembleConfig(members=params["members"], layers=params["layers"], width=params["width"],
                         activation=params["activation"])
    return ens, replace(base_train, batch_size=params["batch_size"], lr=params["lr"])


def _trial(dataset: Dataset, data: SplitData, params: dict, base_train: TrainConfig) -> float:
    """One trial's validation NLL; a function of its parameters and seed alone (the initial weights are drawn
    after seeding, so neither earlier trials in this process nor the process it runs in change them)."""
    ens, tc = _configs(params, base_train)
    torch.manual_seed(tc.seed)
    model = zoo.build("pe-ensemble", dataset.manifest, ens)
    result = fit(model, data.train, data.validation, tc)
    if result.interrupted:  # an unfinished trial is not a result: stop the search, log nothing
        raise KeyboardInterrupt
    return float(sum(result.best_validation) / len(result.best_validation))


TUNE_BACKENDS = ("local", "ray")
"""Where the search's trials run: this machine (in process, or ``workers`` processes) or Ray."""


def _trial_task(task: tuple[object, str, dict, TrainConfig]) -> float:
    """One trial in a worker process or Ray task: open the dataset there, train, return the validation NLL."""
    import torch

    _key, data_dir, params, train = task
    torch.set_num_threads(1)  # one core per worker, as the in-process default
    dataset = Dataset.open(data_dir)
    return _trial(dataset, split_data(dataset), params, train)


def _run_trials(dataset: Dataset, data: SplitData, data_dir: str | Path, todo: list[tuple[object, dict]],
                train: TrainConfig, on_score, workers: int = 1, backend: str = "local",
                address: str | None = None) -> None:
    """Train every ``(key, params)`` of ``todo``; ``on_score(key, params, score)`` as each finishes (in this
    process: in order; in workers: in completion order)."""
    if backend not in TUNE_BACKENDS:
        raise InputError(f"backend={backend!r}: choose one of {', '.join(TUNE_BACKENDS)}")
    if backend == "local" and workers <= 1:
        for key, params in todo:
            on_score(key, params, _trial(dataset, data, params, train))
        return
    tasks = [(key, str(data_dir), params, train) for key, params in todo]
    report = lambda task, score: on_score(task[0], task[2], score)  # noqa: E731
    if backend == "ray":
        from mobipush.core.ray_pool import ray_task_map

        ray_task_map(_trial_task, tasks, workers, report, address=address)
    else:
        from mobipush.core.parallel import parallel_map

        parallel_map(_trial_task, tasks, workers, report)


def sequential_search(data_dir: str | Path, out: str | Path, train: TrainConfig | None = None,
                      progress=None, workers: int = 1, backend: str = "local", address: str | None = None) -> dict:
    """The thesis's search: vary one parameter, keep its best value, move on. Resumable: finished trials
    are kept in ``out/trials.jsonl`` and not run again. The values of one parameter train in parallel with
    ``workers`` > 1 (processes here) or ``backend="ray"``."""
    train = train or TrainConfig()
    out = Path(out)
    dataset = Dataset.open(data_dir)
    out.mkdir(parents=True, exist_ok=True)
    log = out / "trials.jsonl"
    done = {}
    if log.is_file():
        for line in log.read_text().splitlines():
            if line.strip():
                rec = json.loads(line)
                done[json.dumps(rec["params"], sort_keys=True)] = rec["validation_nll"]
    data = split_data(dataset)

    def record(_key, params: dict, score: float) -> None:
        done[json.dumps(params, sort_keys=True)] = score
        with open(log, "a") as f:
            f.write(json.dumps({"params": params, "validation_nll": score}) + "\n")

    best = dict(DEFAULTS)
    for name, values in SEARCH_SPACE.items():
        candidates = [{**best, name: value} for value in values]
        todo = [p for p in candidates if json.dumps(p, sort_keys=True) not in done]
        _run_trials(dataset, data, data_dir, [(None, p) for p in todo], train, record, workers, backend, address)
        scores = {}
        for value, params in zip(values, candidates):
            scores[value] = done[json.dumps(params, sort_keys=True)]
            if progress:
                progress(name, value, scores[value])
        best[name] = min(scores, key=scores.get)
    summary = {"strategy": "sequential", "best": best, "validation_nll": done[json.dumps(best, sort_keys=True)],
               "trials": len(done)}
    atomic_write_bytes(out / "best.json", json.dumps(summary, indent=2).encode())
    return summary


def optuna_search(data_dir: str | Path, out: str | Path, trials: int = 20, train: TrainConfig | None = None,
                  progress=None, workers: int = 1, backend: str = "local", address: str | None = None) -> dict:
    """Optuna TPE over the same space; the study lives in ``out/optuna.db`` and resumes from it. With
    ``workers`` > 1 (or Ray) that many trials are asked for at once and train in parallel."""
    try:
        import optuna
    except ImportError:
        raise InputError("the optuna strategy needs optuna: pip install 'mobipush[all]'") from None
    train = train or TrainConfig()
    out = Path(out)
    dataset = Dataset.open(data_dir)
    out.mkdir(parents=True, exist_ok=True)
    data = split_data(dataset)
    study = optuna.create_study(study_name="mobipush", storage=f"sqlite:///{out / 'optuna.db'}", load_if_exists=True,
                                sampler=optuna.samplers.TPESampler(seed=train.seed))
    distributions = {name: optuna.distributions.CategoricalDistribution(values)
                     for name, values in SEARCH_SPACE.items()}
    finished = lambda: sum(t.state == optuna.trial.TrialState.COMPLETE for t in study.trials)  # noqa: E731
    for stale in study.trials:  # trials an interrupted run asked for and never finished
        if stale.state == optuna.trial.TrialState.RUNNING:
            study.tell(stale.number, state=optuna.trial.TrialState.FAIL)
    while finished() < trials:
        asked = {t.number: t for t in (study.ask(distributions) for _ in range(min(max(workers, 1),
                                                                                   trials - finished())))}

        def tell(number: int, _params: dict, score: float, asked: dict = asked) -> None:
            study.tell(asked[number], score)
            if progress:
                progress("trial", number, score)

        _run_trials(dataset, data, data_dir, [(n, t.params) for n, t in asked.items()], train, tell, workers,
                    backend, address)
    summary = {"strategy": "optuna", "best": study.best_params, "validation_nll": study.best_value,
               "trials": finished()}
    atomic_write_bytes(out / "best.json", json.dumps(summary, indent=2).encode())
    return summary


__all__ = ["SEARCH_SPACE", "compare_models", "comparison_table", "evaluate_model", "optuna_search",
           "sequential_search", "split_data", "train_model"]
