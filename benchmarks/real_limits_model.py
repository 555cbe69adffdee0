"""The box model of the real robot's limits (``models/box-real``): the thesis's recipe (422 navigation episodes,
seed 0, a 3-member probabilistic ensemble of 4 x 128) on data collected under the real profile of section 5.2.2
(0.3 m/s, 0.3 rad/s) instead of the simulated one. Writes OUT/model (the checkpoint to ship), OUT/record.json (the
commands, the provenance, the dataset's and the model's digests, the test metrics and the times); the dataset goes
to a temporary folder unless --keep-data.

    python benchmarks/real_limits_model.py --out results/real-model
    cp -r results/real-model/model/. src/mobipush/assets/models/box-real/
"""

from __future__ import annotations

import argparse
import hashlib
import json
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

EPISODES = 422
SEED = 0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, default=Path("results/real-model"))
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--keep-data", action="store_true", help="keep the dataset in OUT/dataset")
    args = parser.parse_args()

    from mobipush.core.io import atomic_write_bytes, folder_digest
    from mobipush.data.dataset import manifest_hash
    from mobipush.experiments.provenance import current_provenance

    if (args.out / "model").exists():
        raise SystemExit(f"{args.out / 'model'} exists: remove it to make the model again")
    args.out.mkdir(parents=True, exist_ok=True)
    scratch = Path(tempfile.mkdtemp(prefix="box-real-"))
    data = args.out / "dataset" if args.keep_data else scratch / "dataset"
    # the commands a user types, each in a fresh process (a model's initial weights come from torch's generator
    # as a fresh process has it: training in a process that has drawn random numbers gives other weights)
    collect = ["collect", "--out", str(data), "--episodes", str(EPISODES), "--seed", str(SEED), "--limits", "real",
               "--workers", str(args.workers), "--json"]
    train = ["train", "--data", str(data), "--out", str(args.out / "model"), "--json"]
    try:
        start = time.perf_counter()
        counts = _mobipush(collect)
        collect_s = time.perf_counter() - start
        start = time.perf_counter()
        metrics = _mobipush(train)
        train_s = time.perf_counter() - start
        record = {
            "what": "the box model of the real limits: navigation data collected under them, the thesis's recipe",
            "commands": [f"mobipush collect --out DATA --episodes {EPISODES} --seed {SEED} --limits real",
                         "mobipush train --data DATA --out OUT/model",
                         f"(both run by: python benchmarks/real_limits_model.py --out {args.out})"],
            "collection": {"episodes": EPISODES, "seed": SEED, "limits": "real", "samples": counts["samples"],
                           "manifest_sha256": manifest_hash(data), "seconds": round(collect_s, 1)},
            "training": {"epochs": metrics["epochs"], "seconds": round(train_s, 1)},
            "test": {key: metrics[key] for key in ("position_error_mm_at_horizon", "angle_error_deg_at_horizon",
                                                   "nll", "coverage")},
            "model_sha256": folder_digest(args.out / "model"),
            "weights_sha256": hashlib.sha256((args.out / "model" / "weights.safetensors").read_bytes()).hexdigest(),
            "provenance": current_provenance() | {"torch_threads": 1},  # the CLI trains on one thread
        }
        atomic_write_bytes(args.out / "record.json", (json.dumps(record, indent=2) + "\n").encode())
        print(json.dumps(record, indent=2))
    finally:
        shutil.rmtree(scratch, ignore_errors=True)


def _mobipush(arguments: list[str]) -> dict:
    """Run ``python -m mobipush.cli ARGUMENTS`` (one ending in --json) and return its JSON."""
    done = subprocess.run([sys.executable, "-m", "mobipush.cli", *arguments], capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise SystemExit(f"mobipush {' '.join(arguments)} failed ({done.returncode}): {done.stderr[-2000:]}")
    return json.loads(done.stdout)


if __name__ == "__main__":
    main()
