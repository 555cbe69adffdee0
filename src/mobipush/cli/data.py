"""Data commands: ``collect``, ``collect-family``, ``inspect-data``."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from mobipush.cli.app import command
from mobipush.cli.common import OBJECT_HELP, ROBOT_HELP, on_interrupt, progress_bar, report
from mobipush.errors import BadInput


@command("collect", "data")
def collect(
    out: Annotated[Path, typer.Option(metavar="DIR", help="Dataset folder to write (new or empty, or --resume).")],
    episodes: Annotated[int, typer.Option(help="Episodes to collect (the thesis: 422).")] = 422,
    seed: Annotated[int, typer.Option(help="Seed; the same seed gives the same bytes.")] = 0,
    obj: Annotated[str, typer.Option("--obj", metavar="SPEC", help=OBJECT_HELP)] = "box",
    policy: Annotated[str, typer.Option(metavar="NAME", help="navigation, random or controller:NAME.")] = "navigation",
    limits: Annotated[str, typer.Option(metavar="sim|real", help="Limit profile (Table 4.3).")] = "sim",
    robot: Annotated[str, typer.Option("--robot", metavar="SPEC", help=ROBOT_HELP)] = "husky",
    workers: Annotated[int, typer.Option(help="Worker processes (0: all cores).")] = 0,
    model: Annotated[str, typer.Option(metavar="DIR|NAME|default", help="Dynamics model of a controller:mppi "
                                                                        "policy.")] = "default",
    resume: Annotated[bool, typer.Option("--resume", help="Continue an interrupted collection in DIR.")] = False,
    as_json: Annotated[bool, typer.Option("--json", help="Print the counts as one JSON object.")] = False,
) -> None:
    """Collect pushing data (section 3.3.1) into a Parquet dataset."""
    from mobipush.collection import CollectionConfig, check_output_folder
    from mobipush.collection import collect as run_collection

    config = CollectionConfig(episodes=episodes, seed=seed, obj=obj, policy=policy, limits=limits, robot=robot,
                              model=model)  # validates
    if workers < 0:
        raise BadInput(f"--workers={workers} must be >= 0")
    check_output_folder(out, resume)
    with progress_bar(quiet=as_json) as bar:
        task = bar.add_task("collecting", total=episodes, info="")
        with on_interrupt(f"finished episodes are kept in {out}; rerun with --resume"):
            manifest = run_collection(config, out, workers=workers or None, resume=resume,
                                      progress=lambda done, total: bar.update(task, completed=done))
    report({"out": str(out), "episodes": manifest["episodes"], "samples": manifest["samples"],
            "complete": manifest["complete"]}, as_json)


@command("collect-family", "data")
def collect_family(
    out: Annotated[Path, typer.Option(metavar="DIR", help="Family folder (a rerun continues it).")],
    objects: Annotated[int, typer.Option(help="Random objects (boxes and cylinders).")] = 40,
    episodes: Annotated[int, typer.Option(help="Episodes per object.")] = 30,
    seed: Annotated[int, typer.Option(help="Seed of the objects and their episodes.")] = 0,
    policy: Annotated[str, typer.Option(metavar="NAME", help="navigation, random or controller:NAME.")] = "navigation",
    workers: Annotated[int, typer.Option(help="Worker processes (0: all cores).")] = 0,
    as_json: Annotated[bool, typer.Option("--json", help="Print the counts as one JSON object.")] = False,
) -> None:
    """Collect data from many random objects, one dataset each, for one model of them all (train --context)."""
    from mobipush.collection.family import FamilyConfig
    from mobipush.collection.family import collect_family as run_family

    config = FamilyConfig(objects=objects, episodes=episodes, seed=seed, policy=policy)  # validates
    if workers < 0:
        raise BadInput(f"--workers={workers} must be >= 0")
    with progress_bar(quiet=as_json) as bar:
        task = bar.add_task("collecting", total=objects * episodes, info="")
        with on_interrupt(f"finished episodes are kept in {out}; rerun the command to continue"):
            family = run_family(config, out, workers=workers or None,
                                progress=lambda done, total: bar.update(task, completed=done))
    report({"out": str(out), "objects": len(family["objects"]), "episodes_per_object": episodes}, as_json)


@command("inspect-data", "data")
def inspect_data(
    data: Annotated[Path, typer.Argument(metavar="DIR", help="Dataset folder.")],
    plot: Annotated[Path | None, typer.Option(metavar="FILE.png", help="Draw Figures 3.6-3.8: the object relative "
                                                                       "to the robot and both bodies' velocities, "
                                                                       "before and after preprocessing.")] = None,
    episode: Annotated[int | None, typer.Option(help="Plot this episode only (default: every row).")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
) -> None:
    """Validate a dataset (manifest, every shard) and print its counts and split sizes."""
    from mobipush.data import Dataset, contact_mask, spike_mask

    dataset = Dataset.open(data)
    if episode is not None and episode not in dataset.episodes:
        raise BadInput(f"--episode {episode} is not in {data} (episodes {dataset.episodes[0]}-{dataset.episodes[-1]})")
    arrays = dataset.arrays()
    keep = contact_mask(arrays["robot"], arrays["object"]) & spike_mask(arrays["robot"], arrays["object"])
    split = dataset.split()
    if plot is not None:
        from mobipush.viz.data import plot_preprocessing

        shown = dataset.arrays([episode]) if episode is not None else arrays
        plot_preprocessing(shown["robot"], shown["object"], plot,
                           title=data.name + (f", episode {episode}" if episode is not None else ""))
    report({"episodes": len(dataset.episodes), "rows": dataset.num_rows, "rows_in_contact": int(keep.sum()),
            "object": dataset.manifest["object"]["name"], "policy": dataset.manifest["policy"],
            "split_episodes": [len(split.train), len(split.validation), len(split.test)],
            **({"plot": str(plot)} if plot is not None else {})}, as_json)
