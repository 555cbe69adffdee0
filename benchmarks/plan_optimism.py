"""How optimistic is the plan the pushing MPPI chooses? A diagnostic of "more samples do not help".

For every plan made within 0.4 m of the goal, the highest-weighted sample's predicted goal distance ``--ahead``
control steps on is set against the distance the object really has that many steps later; the mean of
"realized minus predicted" per band of distance is the plan's optimism (positive: the model promised more
progress than the push made). With K samples the chosen one is the best of K under the learned model, so the
larger K, the more the choice favours samples whose progress the model overstates (a winner's curse).

    python benchmarks/plan_optimism.py --samples 256 1024 --seeds 3000-3003
    python benchmarks/plan_optimism.py --samples 1024 --weight c5_overshoot=0 --seeds 3000-3003
    python benchmarks/plan_optimism.py --samples 1024 --mppi temperature=1.0 --mppi noise_sigma=[0.1,0.2]
    python benchmarks/plan_optimism.py --samples 256 1024 --pushing 'propagation="each-member"'
    python benchmarks/plan_optimism.py --samples 1024 --emulate-bfloat16 normalised

``--emulate-bfloat16 STACK`` rounds the model's matmul inputs, weights and outputs to bfloat16, the arithmetic of a CPU
with native bfloat16 (AMX, AVX512-BF16: products exact in float32, float32 sums, each layer's output stored in
bfloat16), where ``matmul_dtype="auto"`` picks bfloat16 for rollouts of 512 samples and more; here, at float32's
speed, on CPUs that emulate bfloat16 20x slower.

Tuning seeds by default (3000 on), never the development or evaluation blocks (mobipush.core.seeds). Prints a table
per K and band and, with
``--out``, writes the same as JSON (with the command and commit).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from mobipush.core.episode import THESIS_GOALS
from mobipush.core.parallel import parallel_map
from mobipush.core.seeds import refuse_for_tuning
from mobipush.errors import InputError

BF16_STACKS = ("normalised", "folded")
"""The bfloat16 stacks :func:`emulate_bfloat16` can round as (``--emulate-bfloat16``)."""
BANDS = ((0.2, 0.4), (0.09, 0.2), (0.0, 0.09))
"""Distance bands [m] of the object from the goal at planning time (0.09 m: the shared arrival radius)."""


def optimism_by_band(now: np.ndarray, predicted: np.ndarray, realized: np.ndarray, ahead: int,
                     bands=BANDS) -> list[dict]:
    """Per band of ``now``, the plans' optimism and the progress actually made.

    Args:
        now: ``(P,)`` goal distance of the object when plan ``i`` was made (one plan per control step).
        predicted: ``(P,)`` the chosen sample's predicted goal distance ``ahead`` steps after plan ``i``.
        realized: ``(N,)`` the object's goal distance at every control step of the push (``N >= P``).
        ahead: steps between a plan and the distance it is compared with; plans closer than that to the
            push's end are left out.

    Returns:
        one dict per band that has plans: ``band``, ``plans``, ``optimism`` (mean realized minus predicted
        distance [m]) and ``progress`` (mean distance gained in those ``ahead`` steps [m]).
    """
    now, predicted, realized = (np.asarray(a, dtype=float) for a in (now, predicted, realized))
    index = np.arange(len(now))
    kept = index + ahead < len(realized)
    later = realized[index[kept] + ahead]
    rows = []
    for low, high in bands:
        in_band = (now[kept] >= low) & (now[kept] < high)
        if in_band.any():
            rows.append({"band": [low, high], "plans": int(in_band.sum()),
                         "optimism": float(np.mean(later[in_band] - predicted[kept][in_band])),
                         "progress": float(np.mean(now[kept][in_band] - later[in_band]))})
    return rows


def emulate_bfloat16(model, stack: str = "normalised") -> None:
    """Make ``model``'s forward pass (:meth:`~mobipush.models.ensemble.GaussianEnsemble.forward_layers`, called with
    its float32 layers) round as its native bfloat16 one does: the layer input, weights and biases rounded to
    bfloat16, the product summed in float32, the result and its activation rounded to bfloat16 again, per member.
    ``stack``: ``normalised``, the model's bfloat16 stack (the inputs normalised in float32 first); ``folded``, the
    float32 stack with the normalisation folded into the first layer, cast to bfloat16 (what bfloat16 matmuls ran
    before the stack kept the normalisation outside)."""
    import torch

    def rounded(t):
        return t.to(torch.bfloat16).to(torch.float32)

    if stack not in BF16_STACKS:
        raise InputError(f"stack={stack!r}: choose one of {', '.join(BF16_STACKS)}")
    native = model.folded_layers(torch.bfloat16) if stack == "normalised" else None

    def forward_layers(h, layers, per_member, workspace=None):
        if native is not None:  # the float32 layers handed in are folded; use the bfloat16 stack's own values
            h, layers = (h - native.input_shift) * native.input_scale, native
        last = len(layers.weights) - 1
        outs = []
        for m in range(model.members):
            hm = rounded(h if h.dim() == 2 else h[m])
            for i in range(last + 1):
                hm = rounded(torch.addmm(rounded(layers.member_biases[i][m]), hm,
                                         rounded(layers.member_weights[i][m])))
                if i < last:
                    hm = rounded(model.activation(hm))
            outs.append(hm)
        return torch.stack(outs)

    model.forward_layers = forward_layers


def run_push(item: tuple) -> dict:
    """One push ``(samples, weights, mppi, pushing, bfloat16, goal, seed, ahead)`` (``mppi``, ``pushing``:
    MPPIConfig and PushingConfig overrides; ``bfloat16``: None or the stack of :func:`emulate_bfloat16`) with
    its plans
    logged: the push's outcome, ``now``, ``predicted`` and ``realized`` as lists (see :func:`optimism_by_band`)."""
    import warnings

    import torch

    from mobipush.control.mppi import MPPIConfig
    from mobipush.control.push_cost import PushCostWeights
    from mobipush.control.pushing import PushingConfig, PushingMPPI
    from mobipush.experiments import run_episode
    from mobipush.models.resolve import load_model

    samples, weights, mppi, pushing, bfloat16, goal, seed, ahead = item
    torch.set_num_threads(1)
    warnings.simplefilter("ignore", RuntimeWarning)
    model = load_model("default", obj="box")
    if bfloat16:
        emulate_bfloat16(model, bfloat16)
        pushing = {**pushing, "matmul_dtype": "float32"}
    controller = PushingMPPI(model, MPPIConfig(seed=seed, samples=samples, **mppi),
                             PushingConfig(weights=PushCostWeights(**weights), **pushing))
    now, predicted = [], []

    def log_plan(state, command, next_state) -> None:
        """After each period: the plan made for ``state`` (the highest-weighted sample) ``ahead`` steps on."""
        chosen = controller.planned_path()[ahead - 1, 2:4]  # object x, y
        now.append(float(np.hypot(state.object[0] - goal[0], state.object[1] - goal[1])))
        predicted.append(float(np.hypot(chosen[0] - goal[0], chosen[1] - goal[1])))

    result = run_episode(controller, goal, seed, name="mppi", observer=log_plan)
    realized = np.hypot(result.object[:, 0] - goal[0], result.object[:, 1] - goal[1])
    return {"samples": samples, "goal": list(goal), "seed": seed, "stop_reason": result.stop_reason,
            "accuracy": float(result.accuracy), "now": now, "predicted": predicted, "realized": realized.tolist()}


def summarize(pushes: list[dict], ahead: int) -> dict:
    """Pooled over the pushes of one K: the bands of :func:`optimism_by_band`, mean accuracy and stalls."""
    # each push's plans compared with its own realized distances, then pooled (weighted by plans per band)
    per_push = [optimism_by_band(p["now"], p["predicted"], p["realized"], ahead) for p in pushes]
    bands = []
    for low, high in BANDS:
        rows = [r for rows in per_push for r in rows if r["band"] == [low, high]]
        plans = sum(r["plans"] for r in rows)
        if plans:
            bands.append({"band": [low, high], "plans": plans,
                          "optimism": sum(r["optimism"] * r["plans"] for r in rows) / plans,
                          "progress": sum(r["progress"] * r["plans"] for r in rows) / plans})
    return {"pushes": len(pushes), "accuracy": float(np.mean([p["accuracy"] for p in pushes])),
            "stalled": sum(p["stop_reason"] == "stalled" for p in pushes), "bands": bands}


def parse_overrides(items: list[str], option: str) -> dict:
    """``NAME=VALUE`` items (JSON values: ``0.5``, ``[0.1,0.2]``) as keyword overrides."""
    out = {}
    for item in items:
        name, _, value = item.partition("=")
        try:
            parsed = json.loads(value)
        except ValueError:
            raise SystemExit(f"{option} {item!r}: {value!r} is not a JSON value") from None
        out[name] = tuple(parsed) if isinstance(parsed, list) else parsed
    return out


def check_overrides(option: str, kind: type, values: dict) -> None:
    """SystemExit naming ``option`` when ``kind(**values)`` refuses a name or a value."""
    try:
        kind(**values)
    except TypeError:
        raise SystemExit(f"{option}: {sorted(values)} holds a name that {kind.__name__} lacks") from None
    except InputError as error:
        raise SystemExit(f"{option}: {error}") from None


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--samples", type=int, nargs="+", default=[256, 1024], help="values of K")
    parser.add_argument("--weight", action="append", default=[], metavar="NAME=VALUE",
                        help="a PushCostWeights override, e.g. c5_overshoot=0")
    parser.add_argument("--mppi", action="append", default=[], metavar="NAME=VALUE",
                        help="an MPPIConfig override, e.g. temperature=1.0 or noise_sigma=[0.1,0.2]")
    parser.add_argument("--pushing", action="append", default=[], metavar="NAME=VALUE",
                        help="a PushingConfig override, e.g. propagation=each-member or member_cost=mean")
    parser.add_argument("--emulate-bfloat16", choices=BF16_STACKS, default=None,
                        help="round the model's matmuls as a CPU with native bfloat16 does (see above), with the "
                             "model's bfloat16 stack (normalised) or the folded one bfloat16 ran before")
    parser.add_argument("--seeds", default="3000-3003", help="half-open range A-B")
    parser.add_argument("--ahead", type=int, default=5, help="control steps between a plan and its check")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", type=Path, default=None, help="JSON file to write")
    args = parser.parse_args(argv)
    weights, mppi = parse_overrides(args.weight, "--weight"), parse_overrides(args.mppi, "--mppi")
    pushing = parse_overrides(args.pushing, "--pushing")
    from mobipush.control.mppi import MPPIConfig
    from mobipush.control.push_cost import PushCostWeights
    from mobipush.control.pushing import PushingConfig

    # a bad name or value is an error before any push runs
    for option, kind, values in (("--weight", PushCostWeights, weights), ("--mppi", MPPIConfig, mppi),
                                 ("--pushing", PushingConfig, pushing)):
        check_overrides(option, kind, values)
    if not 1 <= args.ahead <= 20:
        raise SystemExit(f"--ahead {args.ahead} must be within the horizon, 1..20")
    first, last = (int(s) for s in args.seeds.split("-"))
    try:
        refuse_for_tuning(range(first, last), "plan_optimism")
    except InputError as exc:
        parser.error(str(exc))
    items = [(k, weights, mppi, pushing, args.emulate_bfloat16, goal, seed, args.ahead)
             for k in args.samples for goal in THESIS_GOALS for seed in range(first, last)]
    pushes: list[dict] = []

    def report(item, push):
        pushes.append(push)
        print(f"  [{len(pushes)}/{len(items)}] K={push['samples']} goal {tuple(push['goal'])} seed {push['seed']}: "
              f"{push['stop_reason']}, {push['accuracy']:.3f} m", flush=True)

    parallel_map(run_push, items, args.workers, on_result=report)
    pushes.sort(key=lambda p: (p["goal"], p["seed"]))  # completion order varies; the pooled sums must not
    summary = {}
    print(f"\nplans within 0.4 m of the goal; optimism = realized minus predicted goal distance {args.ahead} steps on")
    print(f"{'K':>6} {'band [m]':>12} {'plans':>6} {'optimism [m]':>13} {'progress [m]':>13}")
    for k in args.samples:
        summary[str(k)] = summarize([p for p in pushes if p["samples"] == k], args.ahead)
        for band in summary[str(k)]["bands"]:
            print(f"{k:>6} {band['band'][0]:>5.2f}-{band['band'][1]:<5.2f} {band['plans']:>6} "
                  f"{band['optimism']:>+13.4f} {band['progress']:>+13.4f}")
        print(f"{k:>6} accuracy {summary[str(k)]['accuracy']:.3f} m, stalled {summary[str(k)]['stalled']} of "
              f"{summary[str(k)]['pushes']}")
    if args.out is not None:
        from mobipush.core.io import atomic_write_bytes
        from mobipush.core.source import source_commit

        commit, dirty = source_commit()
        record = {"command": "python benchmarks/plan_optimism.py " + " ".join(sys.argv[1:] if argv is None else argv),
                  "git_commit": commit, "git_dirty": dirty, "weights": weights, "mppi": mppi, "pushing": pushing,
                  "emulate_bfloat16": args.emulate_bfloat16, "ahead": args.ahead, "seeds": args.seeds,
                  "by_samples": summary}
        atomic_write_bytes(args.out, json.dumps(record, indent=2).encode())
    return summary


if __name__ == "__main__":
    main()
