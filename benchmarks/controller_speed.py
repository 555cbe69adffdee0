"""The deployed controller's speed on this machine: ``bench-mppi`` over a grid of K, threads and rollout loops.

For each K and thread count it runs ``mobipush --threads N bench-mppi -K K --json`` in a fresh process (the
shipped model, a mid-push state), with the hand-fused rollout loop and, with ``--plain-loop``, the plain one it
replaced (the same values), and writes every result, the command, the commit and the machine to
``OUT/<isa family>-<device>.json`` and a Markdown table beside it. The same script times a GPU when one is
there (``--device cuda``, K = 1024, 4096 and 16384).

    python benchmarks/controller_speed.py --out results/speed                      # CPU, K = 150, 256, 1024
    python benchmarks/controller_speed.py --out results/speed --device cuda --samples 1024 4096 16384 --threads 1
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

from mobipush.core.source import commit_record

ROOT = Path(__file__).resolve().parents[1]

COLUMNS = ("K", "threads", "loop", "matmuls", "act [ms]", "engine step [ms]", "plain forwards [ms]", "act / step",
           "step / forwards", "pytorch-mppi [ms]", "speed-up", "features [ms]", "matmul GFLOP/s (square / MPPI)")


def run_one(samples: int, threads: int, plain: bool, device: str, repeats: int, horizon: int) -> dict:
    cmd = [sys.executable, "-m", "mobipush.cli", "--threads", str(threads), "bench-mppi", "-K", str(samples),
           "-T", str(horizon), "--repeats", str(repeats), "--device", device, "--json"] + (["--plain-loop"] if plain else [])
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed:\n{proc.stderr}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def table(rows: list[dict]) -> str:
    lines = ["| " + " | ".join(COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    for r in rows:
        lib = r.get("pytorch_mppi_ms_per_step")
        lines.append("| " + " | ".join([
            str(r["samples"]), str(r["torch_threads"]), r["rollout_loop"], r["matmul_dtype"], f"{r['act_ms']:.1f}",
            f"{r['ms_per_step']:.1f}", f"{r['forward_ms']:.1f}", f"{r['act_over_step']:.2f}",
            f"{r['step_over_forward']:.2f}", "-" if lib is None else f"{lib:.1f}",
            "-" if lib is None else f"{r['speedup_vs_pytorch_mppi']:.2f}x",
            f"{r['phases_ms']['rollout_features_ms']:.1f}",
            f"{r.get('square_gemm_gflops', float('nan')):.0f} / {r.get('mppi_gemm_gflops', float('nan')):.0f}",
        ]) + " |")
    return "\n".join(lines)


CPU_NAMES = {"avx2": "AVX2", "avx512": "AVX-512", "amx": "AMX"}


def readme_table(records: list[dict], earlier_rows: list[dict]) -> str:
    """The README's speed table: each record's fused-loop rows (one record per CPU), beside the earlier CPU's quiet
    engine step of the same K and threads (``results/under-load/rows.json``, float32, a random ensemble of the same
    shape). The plain forwards are float32 always; the step's matmuls are in the precision the row names."""
    earlier = {(r["samples"], r["threads"]): r["quiet"] for r in earlier_rows if r["matmul_dtype"] == "float32"}
    lines = ["| CPU | K | threads | matmuls | act [ms] | engine step [ms] | plain forwards [ms] | step / forwards "
             "| vs pytorch-mppi | earlier CPU's engine step [ms] |", "|---|---|---|---|---|---|---|---|---|---|"]
    for record in records:
        cpu = f"{CPU_NAMES.get(record['machine']['isa_family'], record['machine']['isa_family'])} EPYC"
        for r in record["rows"]:
            if r["rollout_loop"] != "fused":
                continue
            before = earlier.get((r["samples"], r["torch_threads"]))
            lines.append(f"| {cpu} | {r['samples']} | {r['torch_threads']} | {r.get('matmul_dtype', 'float32')} | "
                         f"{r['act_ms']:.1f} | {r['ms_per_step']:.1f} | {r['forward_ms']:.1f} | "
                         f"{r['step_over_forward']:.2f} | {r['speedup_vs_pytorch_mppi']:.2f}x | "
                         f"{'-' if before is None else f'{before:.1f}'} |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--samples", type=int, nargs="+", default=[150, 256, 1024])
    parser.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument("--horizon", type=int, default=20,
                        help="T (20: the committed records' and the earlier CPU's rows; the deployed MPPI plans 30)")
    parser.add_argument("--no-plain", action="store_true", help="Skip the plain loop's runs.")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    # the commit measured: taken before the runs (a change made while they run is not what they timed)
    taken = commit_record(short=False)
    commit, dirty = taken["commit"], taken["git_dirty"]
    rows = []
    for samples in args.samples:
        for threads in args.threads:
            for plain in (False,) if args.no_plain else (False, True):
                rows.append(run_one(samples, threads, plain, args.device, args.repeats, args.horizon))
                r = rows[-1]
                print(f"K={samples} threads={threads} {r['rollout_loop']}: act {r['act_ms']:.1f} ms, step "
                      f"{r['ms_per_step']:.1f} ms, forwards {r['forward_ms']:.1f} ms", flush=True)
    first = rows[0]
    machine = {k: first[k] for k in ("cpu", "isa_family", "cpu_flags", "torch", "torch_cpu_capability", "device")}
    if "gpu" in first:
        machine["gpu"] = first["gpu"]
    record = {"command": "python benchmarks/controller_speed.py " + " ".join(sys.argv[1:]), "git_commit": commit,
              "git_dirty": dirty, "machine": machine, "settings": {"repeats": args.repeats, "horizon": args.horizon,
                                                                   "model": "shipped (box-sim)"},
              "rows": rows}
    args.out.mkdir(parents=True, exist_ok=True)
    name = f"{machine['isa_family']}-{args.device.split(':')[0]}"
    (args.out / f"{name}.json").write_text(json.dumps(record, indent=1) + "\n")
    where = machine.get("gpu") or f"{machine['cpu']} ({machine['isa_family']}: {machine['cpu_flags']})"
    (args.out / f"{name}.md").write_text(
        f"# Controller speed on {where}\n\n`{record['command']}` at commit `{commit[:12]}`"
        f"{' (with local changes)' if dirty else ''}; medians of {args.repeats} interleaved calls, T = {args.horizon}, the "
        f"shipped model; torch {machine['torch']} ({machine['torch_cpu_capability']}).\n\n{table(rows)}\n")
    print(table(rows))


if __name__ == "__main__":
    main()
