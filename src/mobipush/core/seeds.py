"""Seed blocks: which seeds tune, which develop, and which are held out for the final tables.

Every experiment draws its episodes' seeds from one block; seed ``s`` fixes the episode's initial state, its
friction draw and the controllers' sampling (design.md, the episode protocol), so two blocks never share an
episode.

- **Tuning seeds** (below :data:`DEVELOPMENT_SEEDS`): everything tuned was tuned on these (1000-1001 for flat
  plates, 3000-3012 for the controllers' searches, 5000 on for ``mobipush learn``'s own evaluations).
- **Development seeds** (:data:`DEVELOPMENT_SEEDS`, 10000-10999): the suites' seeds until the held-out block
  existed. They were run again after changes (the obstacle suite six times while its weights were tuned), so
  their tables are labelled development tables: close to held out, not strictly.
- **Evaluation seeds** (:data:`EVALUATION_SEEDS`, 100000-100999): held out. Nothing is tuned on them; they are
  run once per release, from a clean tree, after all tuning, for the final tables (``mobipush bench --block
  evaluation``).

Tuning commands and scripts call :func:`refuse_for_tuning`.
"""

from __future__ import annotations

from collections.abc import Iterable

from mobipush.errors import InputError

DEVELOPMENT_SEEDS = range(10_000, 11_000)
"""The suites' seeds before the held-out block (10000-10029, 10000-10099 for free-100): development tables."""
EVALUATION_SEEDS = range(100_000, 101_000)
"""The held-out block: final tables only, once per release, never tuned on."""
SEED_BLOCKS: dict[str, range] = {"development": DEVELOPMENT_SEEDS, "evaluation": EVALUATION_SEEDS}
"""A suite's ``--block``: where its seeds start."""
TUNING_EXAMPLE = "3000-3012"


def block_of(seed: int) -> str:
    """``evaluation``, ``development`` or ``tuning``: the block a seed belongs to."""
    for name, block in SEED_BLOCKS.items():
        if seed in block:
            return name
    return "tuning"


def first_seed(block: str) -> int:
    """The first seed of a named block.

    Raises:
        InputError: an unknown block name.
    """
    if block not in SEED_BLOCKS:
        raise InputError(f"seed block {block!r}: choose one of {', '.join(SEED_BLOCKS)}")
    return SEED_BLOCKS[block].start


def refuse_for_tuning(seeds: Iterable[int], what: str = "tuning") -> None:
    """Refuse seeds of the development or evaluation block for tuning.

    Raises:
        InputError: naming the first refused seed and its block.
    """
    for seed in seeds:
        block = block_of(int(seed))
        if block != "tuning":
            span = SEED_BLOCKS[block]
            raise InputError(f"{what}: seed {seed} is in the {block} block ({span.start}-{span.stop - 1}), which "
                             f"tuning must not see; tune on seeds below {DEVELOPMENT_SEEDS.start}, e.g. "
                             f"{TUNING_EXAMPLE}")
