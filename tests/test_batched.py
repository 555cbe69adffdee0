"""Episodes planned together: each record equals the episode run alone with the same seed, bit for bit, at the
per-episode precision; the episode loop's stepper is the loop of run_episode."""

import numpy as np
import pytest

from mobipush.control.batched import BatchedPlanner
from mobipush.core import EpisodeProtocol
from mobipush.errors import InputError
from mobipush.experiments import run_episode
from mobipush.experiments.batched import BatchJob, batch_controllers, run_batch
from mobipush.registry import ControllerRequest, default_registry
from mobipush.world import Scenario

PROTOCOL = EpisodeProtocol(timeout=4.0, rest_timeout=0.5)
JOBS = [((3.0, 0.0), 10000), ((2.0, 1.0), 10001), ((3.0, -1.5), 10002)]


@pytest.fixture(scope="module")
def mppi():
    return default_registry().build("mppi", ControllerRequest(samples=64))  # a multiple of 32: see test_rows_of_32


def test_batched_episodes_equal_the_unbatched_ones(mppi):
    alone = [run_episode(mppi, goal, seed, Scenario(), PROTOCOL, name="mppi") for goal, seed in JOBS]
    controllers = batch_controllers(mppi, len(JOBS))
    together = run_batch([BatchJob(c, g, s, Scenario(), PROTOCOL, "mppi") for c, (g, s) in zip(controllers, JOBS)])
    for a, b in zip(alone, together, strict=True):
        assert a.metrics() == b.metrics()
        np.testing.assert_array_equal(a.object, b.object)
        np.testing.assert_array_equal(a.commands, b.commands)


def test_a_batch_mixes_planners_and_other_controllers(mppi):
    adaptive = default_registry().build("adaptive", ControllerRequest())
    alone = run_episode(adaptive, (3.0, 0.0), 7, Scenario(), PROTOCOL, name="adaptive")
    jobs = [BatchJob(adaptive, (3.0, 0.0), 7, Scenario(), PROTOCOL, "adaptive"),
            BatchJob(mppi.sibling(), (2.0, 1.0), 8, Scenario(), PROTOCOL, "mppi")]
    results = run_batch(jobs)
    assert results[0].metrics() == alone.metrics() and results[1].controller == "mppi"


def test_batches_refuse_shared_or_mismatched_controllers(mppi):
    with pytest.raises(ValueError, match="own controller"):
        run_batch([BatchJob(mppi, (3.0, 0.0), 1), BatchJob(mppi, (3.0, 0.0), 2)])
    other_k = default_registry().build("mppi", ControllerRequest(samples=16))
    with pytest.raises(InputError, match="share the model"):
        BatchedPlanner([mppi, other_k])
    with pytest.raises(InputError, match="precision"):
        BatchedPlanner([mppi], precision="half")
    with pytest.raises(TypeError, match="sibling"):
        batch_controllers(object(), 2)


def test_batch_precision_is_faster_rounding_but_still_pushes(mppi):
    controllers = batch_controllers(mppi, 2)
    results = run_batch([BatchJob(c, (3.0, 0.0), s, Scenario(), EpisodeProtocol(timeout=8.0), "mppi")
                         for c, s in zip(controllers, (2, 3))], precision="batch")
    # moved most of the way, 3 m from the start (float32 episodes: 0.23 and 0.21 m left after 8 s, bfloat16 0.14 and
    # 0.23 m; seed 1 is a slow start, 1.3-1.7 m left at either precision, so it says nothing about the rounding)
    assert all(np.hypot(*(r.object[-1, 0:2] - (3.0, 0.0))) < 0.5 for r in results)


def test_rows_of_32_make_a_batched_rollout_bitwise_equal(mppi):
    """CPU matmuls block rows by 32: a batch of episodes' samples rolls out bit for bit as each episode's own
    rollout when K is a multiple of 32 (the default 256); otherwise the tail rows may differ in the last bits."""
    import torch

    rollout = mppi.rollout
    gen = torch.Generator().manual_seed(0)
    for k, exact in ((64, True), (48, False)):
        starts = [torch.randn(14, generator=gen) * 0.1 for _ in range(3)]
        actions = [torch.rand(k, 20, 2, generator=gen) * 0.5 for _ in range(3)]
        alone = torch.cat([rollout.rollout(x, a) for x, a in zip(starts, actions)])
        together = rollout.rollout(torch.cat([x.expand(k, 14) for x in starts]), torch.cat(actions), precision_batch=k)
        assert torch.equal(alone, together) or not exact
        assert float((alone - together).abs().max()) < 1e-4
