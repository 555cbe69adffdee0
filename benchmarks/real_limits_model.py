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
import json
import shutil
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

    from mobipush.collection import CollectionConfig, collect
    from mobipush.control.threads import use_threads
    from mobipush.core.io import atomic_write_bytes, folder_digest
    from mobipush.data.dataset import manifest_hash
    from mobipush.experiments.provenance import current_provenance
    from mobipush.models.workflow import train_model

    if (args.out / "model").exists():
        raise SystemExit(f"{args.out / 'model'} exists: remove it to make the model again")
    args.out.mkdir(parents=True, exist_ok=True)
    use_threads(1)  # as `mobipush train` trains: the same weights bit for bit
    provenance = current_provenance()
    scratch = Path(tempfile.mkdtemp(prefix="box-real-"))
    data = args.out / "dataset" if args.keep_data else scratch / "dataset"
    try:
        start = time.perf_counter()
        manifest = collect(CollectionConfig(episodes=EPISODES, seed=SEED, obj="box", limits="real"), data,
                           workers=args.workers)
        collect_s = time.perf_counter() - start
        start = time.perf_counter()
        _, result, metrics = train_model(data, args.out / "model", "pe-ensemble")
        train_s = time.perf_counter() - start
        record = {
            "what": "the box model of the real limits: navigation data collected under them, the thesis's recipe",
            "commands": [f"mobipush collect --out DATA --episodes {EPISODES} --seed {SEED} --limits real",
                         "mobipush train --data DATA --out OUT/model",
                         f"(both run by: python benchmarks/real_limits_model.py --out {args.out})"],
            "collection": {"episodes": EPISODES, "seed": SEED, "limits": "real", "samples": manifest["samples"],
                           "manifest_sha256": manifest_hash(data), "seconds": round(collect_s, 1)},
            "training": {"epochs": result.epochs, "best_epoch": list(result.best_epoch),
                         "seconds": round(train_s, 1)},
            "test": {"position_error_mm_at_horizon": metrics.position_error_mm[-1],
                     "angle_error_deg_at_horizon": metrics.angle_error_deg[-1], "nll": metrics.nll},
            "model_sha256": folder_digest(args.out / "model"),
            "provenance": provenance,
        }
        atomic_write_bytes(args.out / "record.json", (json.dumps(record, indent=2) + "\n").encode())
        print(json.dumps(record, indent=2))
    finally:
        shutil.rmtree(scratch, ignore_errors=True)


if __name__ == "__main__":
    main()
