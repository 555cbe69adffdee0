"""One MPPI control step, quiet and with other processes on the cores, for each thread count and matmul dtype.

A robot's computer runs other processes beside the controller. This runs ``mobipush bench-mppi`` in a
subprocess per setting, first alone and then beside a competing load (``busy``: one pure-Python busy
loop; ``bench``: another ``bench-mppi --samples 1024`` with torch's default threads, looping), and prints
the median ms per step of each, side by side::

    python benchmarks/step_under_load.py --samples 256 1024 --threads 1 2 --dtypes float32 bfloat16

``--json FILE`` also writes the rows. Each row comes from one run of the script, so ratios within a row
are what to compare on a shared machine.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

BUSY = "while True: pass"
BENCH_LOOP = [sys.executable, "-m", "mobipush.cli", "--threads", "0", "bench-mppi", "--samples", "1024",
              "--repeats", "100000", "--skip-pytorch-mppi"]


def step_ms(samples: int, threads: int, dtype: str, repeats: int) -> float:
    cmd = [sys.executable, "-m", "mobipush.cli", "--threads", str(threads), "bench-mppi", "--samples", str(samples),
           "--matmul-dtype", dtype, "--repeats", str(repeats), "--skip-pytorch-mppi", "--json"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=1800, check=True)
    return float(json.loads(proc.stdout.strip().splitlines()[-1])["ms_per_step"])


def start_load(kind: str) -> subprocess.Popen:
    cmd = [sys.executable, "-c", BUSY] if kind == "busy" else BENCH_LOOP
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    time.sleep(3.0 if kind == "bench" else 0.5)  # let it get going
    return proc


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--samples", type=int, nargs="+", default=[256, 1024])
    parser.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--dtypes", nargs="+", default=["float32", "bfloat16"])
    parser.add_argument("--loads", nargs="+", default=["busy", "bench"], choices=["busy", "bench"])
    parser.add_argument("--repeats", type=int, default=15)
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()
    rows = []
    print(f"cores: {os.cpu_count()}; median ms per step (bench-mppi, T = 20, 3 x 4 x 128 ensemble)")
    print("| K | threads | matmuls | quiet | " + " | ".join(f"with {load}" for load in args.loads) + " |")
    print("|---|---|---|---|" + "---|" * len(args.loads))
    for samples in args.samples:
        for threads in args.threads:
            for dtype in args.dtypes:
                row = {"samples": samples, "threads": threads, "matmul_dtype": dtype,
                       "quiet": step_ms(samples, threads, dtype, args.repeats)}
                for load in args.loads:
                    competitor = start_load(load)
                    try:
                        row[load] = step_ms(samples, threads, dtype, args.repeats)
                    finally:
                        competitor.kill()
                        competitor.wait()
                rows.append(row)
                print(f"| {samples} | {threads} | {dtype} | {row['quiet']:.1f} | "
                      + " | ".join(f"{row[load]:.1f}" for load in args.loads) + " |", flush=True)
    if args.json:
        args.json.write_text(json.dumps(rows, indent=2))


if __name__ == "__main__":
    main()
