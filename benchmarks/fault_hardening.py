"""Before and after the MPPI's hardening against old states, paired on the same seeds as the fault sweep.

The hardening (``PushingConfig.compensate_age``, on by default) plans from the state predicted over its age: the
latency, or the time since the last pose in a dropout, rolled forward with the model under the commands already
sent. This benchmark reruns the MPPI episodes of the sweep's latency and dropout conditions without it
("before"), pairs them with the sweep's own episodes ("after", from ``--sweep``), and, for latency, adds a
robot whose actuation delay is known (``command_delay`` = the latency, as a lab would calibrate it: "calibrated")
and one that infers it while pushing (``estimate_delay``: "estimated").

    python benchmarks/fault_hardening.py [--sweep results/faults] [--out results/faults/hardening] [--workers 2]

Writes ``<out>/<condition>-<variant>/`` suite folders (resumable), ``summary.md`` and ``hardening.json`` (the
command, the commit, every figure). Paired accuracy differences are over the seeds where both variants
succeeded: mean, bootstrap 95 % interval, Wilcoxon p; success rates over all episodes with an exact McNemar p.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
from scipy.stats import binomtest, wilcoxon

from mobipush.core.io import atomic_write_bytes
from mobipush.core.source import commit_record
from mobipush.experiments import BUILTIN_SWEEPS, run_suite
from mobipush.experiments.execution import episode_specs
from mobipush.experiments.fault_sweeps import SEVERITIES, condition_name
from mobipush.experiments.report import paired_bootstrap_ci
from mobipush.experiments.runner import load_records

ROOT = Path(__file__).resolve().parent.parent


def variants(family_key: str, value) -> dict[str, dict]:
    """The MPPI options of each variant rerun here (``after`` is the sweep's default controller)."""
    out = {"before": {"compensate_age": False}}
    if family_key == "latency":
        out["calibrated"] = {"compensate_age": True, "command_delay": float(value)}
        out["estimated"] = {"compensate_age": True, "estimate_delay": True}
    return out


def paired(a: list[dict], b: list[dict]) -> dict:
    """Variant ``b`` against ``a`` on the same (goal, seed)."""
    index = {(tuple(r["goal"]), r["seed"]): r for r in a}
    pairs = [(index[k], r) for r in b if (k := (tuple(r["goal"]), r["seed"])) in index]
    both = [(x["accuracy"], y["accuracy"]) for x, y in pairs if x["success"] and y["success"]]
    d = np.array([y - x for x, y in both])
    gained = sum(1 for x, y in pairs if y["success"] and not x["success"])
    lost = sum(1 for x, y in pairs if x["success"] and not y["success"])
    out = {"episodes": len(pairs), "success": [float(np.mean([x["success"] for x, _ in pairs])),
                                               float(np.mean([y["success"] for _, y in pairs]))],
           "success_gained": gained, "success_lost": lost,
           "success_p": float(binomtest(gained, gained + lost).pvalue) if gained + lost else 1.0,
           "both_successful": len(d)}
    if len(d):
        low, high = paired_bootstrap_ci(d)
        out.update(accuracy=[float(np.mean([x for x, _ in both])), float(np.mean([y for _, y in both]))],
                   accuracy_change=float(d.mean()), ci=[low, high],
                   p=float(wilcoxon(d).pvalue) if len(d) >= 6 and np.any(d != 0) else float("nan"))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sweep", type=Path, default=ROOT / "results" / "faults")
    parser.add_argument("--out", type=Path, default=None)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--batch", type=int, default=4)
    args = parser.parse_args()
    out = args.out or args.sweep / "hardening"
    sweep = BUILTIN_SWEEPS["faults"]
    rows = []
    for family in sweep.families:
        if family.key not in ("latency", "dropout"):
            continue
        for severity in SEVERITIES:
            member = next(m for m in sweep.members if m.name == condition_name(family, severity))
            mppi = replace(member, controllers=("mppi",))
            after = load_records(args.sweep / member.name, episode_specs(mppi))
            if len(after) != len(episode_specs(mppi)):
                sys.exit(f"{args.sweep / member.name} lacks some of its MPPI episodes: run the sweep first")
            results = {"after": after}
            value = family.values[SEVERITIES.index(severity)]
            for variant, options in variants(family.key, value).items():
                suite = replace(mppi, name=f"{member.name}-{variant}", controller_options={"mppi": options})
                results[variant] = run_suite(suite, out / suite.name, workers=args.workers, batch=args.batch)
                print(f"{suite.name}: {len(results[variant])} episodes", flush=True)
            row = {"family": family.name, "severity": severity, "value": family.value_label(severity),
                   "after_vs_before": paired(results["before"], results["after"])}
            for variant in ("calibrated", "estimated"):
                if variant in results:
                    row[f"{variant}_vs_before"] = paired(results["before"], results[variant])
                    row[f"{variant}_vs_after"] = paired(results["after"], results[variant])
            rows.append(row)
    report = {"command": " ".join(["python", "benchmarks/fault_hardening.py", *sys.argv[1:]]),
              **commit_record(short=False),
              "suite": sweep.base.to_dict(), "rows": rows}
    atomic_write_bytes(out / "hardening.json", json.dumps(report, indent=2).encode())
    atomic_write_bytes(out / "summary.md", markdown(report).encode())
    print(markdown(report))


def markdown(report: dict) -> str:
    lines = ["# MPPI hardening against old states: before and after, paired on the same seeds", "",
             f"`{report['command']}` at commit `{report['commit'][:10]}`. Before: `compensate_age = false`; after: "
             "the default (plans from the state predicted over its age); calibrated: also the actuation delay "
             "(`command_delay` = the latency); estimated: the actuation delay inferred while pushing "
             "(`estimate_delay = true`). Success over all episodes (exact McNemar p on the discordant seeds); "
             "accuracy over the seeds where both succeeded (mean change, bootstrap 95 % CI, Wilcoxon p).", "",
             "| Fault | Severity | Comparison | Episodes | Success | p | Accuracy [m] | Change [m] | 95 % CI | p |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for row in report["rows"]:
        for name in ("after_vs_before", "calibrated_vs_before", "calibrated_vs_after", "estimated_vs_before",
                     "estimated_vs_after"):
            label = name.replace("_vs_", " vs ")
            c = row.get(name)
            if c is None:
                continue
            if "accuracy" in c:
                accuracy = f"{c['accuracy'][0]:.3f} -> {c['accuracy'][1]:.3f}"
                change, ci = f"{c['accuracy_change']:+.3f}", f"[{c['ci'][0]:+.3f}, {c['ci'][1]:+.3f}]"
                p_value = f"{c['p']:.2g}"
            else:
                accuracy = change = ci = p_value = "-"
            lines.append(f"| {row['family']} ({row['value']}) | {row['severity']} | {label} | {c['episodes']} "
                         f"| {c['success'][0]:.2f} -> {c['success'][1]:.2f} | {c['success_p']:.2g} | {accuracy} "
                         f"| {change} | {ci} | {p_value} |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    main()
