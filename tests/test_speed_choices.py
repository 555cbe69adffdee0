"""What the deployed controller decides by measuring: its matmul precision and its thread count (on fake timings)."""

import json
import warnings

import pytest
import torch

from mobipush.control.precision import BF16_MIN_SPEEDUP, PrecisionChooser
from mobipush.control.threads import EpisodeThreadPolicy
from mobipush.errors import InputError


def fake_timer(times: dict[str, float], calls: list):
    def timer(dtype: str, samples: int) -> float:
        calls.append((dtype, samples))
        return times[dtype]
    return timer


def test_auto_takes_bfloat16_only_where_native_and_measured_faster(monkeypatch, tmp_path):
    import mobipush.control.precision as precision

    calls = []
    monkeypatch.setattr(precision, "native_bfloat16", lambda device: True)
    fast = PrecisionChooser(fake_timer({"float32": 10.0, "bfloat16": 10.0 / BF16_MIN_SPEEDUP - 0.1}, calls),
                            lambda: "cpu-a", torch.device("cpu"), tmp_path / "cache.json")
    assert fast.auto(1024) == "bfloat16"
    slow = PrecisionChooser(fake_timer({"float32": 10.0, "bfloat16": 9.5}, calls), lambda: "cpu-b",
                            torch.device("cpu"), tmp_path / "cache.json")
    assert slow.auto(1024) == "float32"  # faster, but by less than the margin its accuracy cost asks
    monkeypatch.setattr(precision, "native_bfloat16", lambda device: False)
    emulated = PrecisionChooser(fake_timer({"float32": 10.0, "bfloat16": 1.0}, calls), lambda: "cpu-c",
                                torch.device("cpu"), tmp_path / "cache.json")
    assert emulated.auto(1024) == "float32" and ("float32", 1024) not in calls[4:]  # no timing where emulated


def test_auto_keeps_float32_wherever_a_float32_rollout_fits_the_budget(monkeypatch, tmp_path):
    """bfloat16 costs accuracy and makes a push differ from the same seed's on another CPU: ``auto`` takes it only
    where float32 would miss the budget, by this rule: passes x float32 time x STEP_OVER_FORWARDS > budget."""
    import mobipush.control.precision as precision
    from mobipush.control.precision import STEP_OVER_FORWARDS

    monkeypatch.setattr(precision, "native_bfloat16", lambda device: True)
    budget = 80.0
    fits = 0.99 * budget / (20 * STEP_OVER_FORWARDS)  # ms per pass: 20 passes just within the budget
    chooser = PrecisionChooser(fake_timer({"float32": fits, "bfloat16": fits / 2}, []), lambda: "a", torch.device("cpu"))
    assert chooser.auto(256, 20, budget) == "float32"  # twice as fast, but float32 fits
    assert chooser.auto(256, 21, budget) == "bfloat16"  # one pass more no longer does
    assert chooser.auto(256) == "bfloat16"  # no budget: wherever faster
    slow = PrecisionChooser(fake_timer({"float32": 10 * fits, "bfloat16": 9.5 * fits}, []), lambda: "b",
                            torch.device("cpu"))
    assert slow.auto(256, 20, budget) == "float32"  # over the budget, but bfloat16 is not faster enough to take


def test_the_rollout_takes_bfloat16_only_where_its_float32_horizon_would_not_fit_the_period(monkeypatch):
    import mobipush.control.precision as precision
    from mobipush.control.precision import FLOAT32_BUDGET_SHARE, STEP_OVER_FORWARDS
    from mobipush.control.push_dynamics import PushRollout
    from mobipush.models import GaussianEnsemble

    monkeypatch.setattr(precision, "native_bfloat16", lambda device: True)
    rollout = PushRollout(GaussianEnsemble().eval(), matmul_dtype="auto")
    budget_ms = FLOAT32_BUDGET_SHARE * 1e3 * rollout.dt
    per_pass = {256: 0.5 * budget_ms / (20 * STEP_OVER_FORWARDS), 1024: 2.0 * budget_ms / (20 * STEP_OVER_FORWARDS)}
    rollout.precision.timer = lambda dtype, k: per_pass[k] * (1.0 if dtype == "float32" else 0.5)
    rollout.precision.cache = None
    assert rollout.dtype_for(256, 20) == "float32" and rollout.dtype_for(256, 50) == "bfloat16"
    assert rollout.dtype_for(1024, 20) == "bfloat16"
    assert rollout.dtype_for(256, 20, within_period=False) == "bfloat16"  # a batch run's throughput: speed alone
    x0 = torch.zeros(14)
    rollout.rollout(x0, torch.zeros(256, 20, 2))
    assert rollout.last_dtype == "float32"  # what the records name
    rollout.rollout(x0, torch.zeros(256, 50, 2))
    assert rollout.last_dtype == "bfloat16"
    rollout.rollout(x0, torch.zeros(256, 20, 2), fastest=True)
    assert rollout.last_dtype == "bfloat16"


def test_timings_are_kept_per_cpu_and_size_on_disk_and_a_damaged_cache_is_measured_anew(monkeypatch, tmp_path):
    import mobipush.control.precision as precision

    monkeypatch.setattr(precision, "native_bfloat16", lambda device: True)
    cache = tmp_path / "cache.json"
    calls = []
    first = PrecisionChooser(fake_timer({"float32": 10.0, "bfloat16": 5.0}, calls), lambda: "cpu", torch.device("cpu"),
                             cache)
    assert first.auto(256) == "bfloat16" and len(calls) == 2
    again = PrecisionChooser(fake_timer({"float32": 1.0, "bfloat16": 9.0}, calls), lambda: "cpu", torch.device("cpu"),
                             cache)
    assert again.auto(256) == "bfloat16" and len(calls) == 2  # read from the cache, not timed again
    assert again.auto(512) == "float32" and len(calls) == 4  # another size is timed
    assert set(json.loads(cache.read_text())) == {"cpu|256", "cpu|512"}
    cache.write_text("{not json")
    third = PrecisionChooser(fake_timer({"float32": 1.0, "bfloat16": 9.0}, calls), lambda: "cpu", torch.device("cpu"),
                             cache)
    assert third.auto(256) == "float32" and len(calls) == 6 and "cpu|256" in json.loads(cache.read_text())


def test_a_forced_bfloat16_slower_than_float32_warns_once_with_both_times():
    chooser = PrecisionChooser(fake_timer({"float32": 38.0, "bfloat16": 620.0}, []), lambda: "cpu",
                               torch.device("cpu"), None)
    with pytest.warns(RuntimeWarning, match=r"620\.0 ms against 38\.0 ms per forward pass of 256 samples"):
        chooser.check_forced(256)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert chooser.check_forced(256) is None  # once per size
    assert PrecisionChooser(fake_timer({"float32": 38.0, "bfloat16": 20.0}, []), lambda: "cpu", torch.device("cpu"),
                            None).check_forced(256) is None


def test_the_rollout_warns_when_forced_to_emulated_bfloat16(monkeypatch):
    """On a CPU without native bfloat16 a forced bfloat16 rollout says so, with both times; auto stays float32."""
    import mobipush.control.precision as precision
    from mobipush.control.push_dynamics import PushRollout
    from mobipush.models import GaussianEnsemble

    model = GaussianEnsemble().eval()
    monkeypatch.setattr(precision, "native_bfloat16", lambda device: False)
    rollout = PushRollout(model, matmul_dtype="bfloat16")
    rollout.precision.timer = fake_timer({"float32": 2.0, "bfloat16": 40.0}, [])
    rollout.precision.cache = None  # the fake times, not a real timing another test kept in the session's cache
    with pytest.warns(RuntimeWarning, match="slower than float32"):
        assert rollout.weights_for(64, 20).dtype == torch.bfloat16
    assert PushRollout(model, matmul_dtype="auto").weights_for(64, 20).dtype == torch.float32


def feed(policy: EpisodeThreadPolicy, seconds: float, steps: int = 20) -> int:
    for _ in range(steps):
        policy.record(seconds)
    return policy.choose()


def test_two_threads_when_the_cores_are_free_one_when_they_are_loaded():
    policy = EpisodeThreadPolicy(max_threads=2, budget=0.1, probe_every=100)
    assert policy.choose() == 1  # the first episode: the safe count
    assert feed(policy, 0.080) == 2  # then a probe of two
    assert feed(policy, 0.050) == 2  # free cores: two threads are faster, and within budget
    assert feed(policy, 0.050) == 2
    loaded = EpisodeThreadPolicy(max_threads=2, budget=0.1, probe_every=100)
    loaded.choose()
    assert feed(loaded, 0.090) == 2
    assert feed(loaded, 0.400) == 1  # another process shares the cores: two threads wait at every barrier
    assert feed(loaded, 0.090) == 1


def test_the_budget_decides_before_speed_and_the_other_count_is_probed_again():
    policy = EpisodeThreadPolicy(max_threads=2, budget=0.1, probe_every=4)
    policy.choose()
    feed(policy, 0.060)  # one thread: 60 ms median, within budget
    policy._steps = [0.040] * 17 + [0.300] * 3  # two: faster median, but p90 over the 100 ms budget
    assert policy.choose() == 1
    assert feed(policy, 0.060) == 2  # episode 4: the count not in use is probed again
    assert feed(policy, 0.030) == 2  # and kept, now that it meets the budget and is faster
    short = EpisodeThreadPolicy(max_threads=2, min_steps=5)
    short.choose()
    assert feed(short, 0.2, steps=3) == 1  # too few steps to count: the count stays unknown


def test_one_core_or_bad_settings():
    assert feed(EpisodeThreadPolicy(max_threads=1), 0.5) == 1
    with pytest.raises(InputError, match="budget"):
        EpisodeThreadPolicy(budget=0)


def test_the_controller_sets_threads_per_episode():
    from mobipush.control.pushing import PushingConfig, PushingMPPI
    from mobipush.models import GaussianEnsemble

    before = torch.get_num_threads()
    try:
        controller = PushingMPPI(GaussianEnsemble().eval(), pushing=PushingConfig(threads="auto"))
        controller.reset(0)
        assert torch.get_num_threads() == 1 and controller.thread_policy.current == 1
        PushingMPPI(GaussianEnsemble().eval(), pushing=PushingConfig(threads=2)).reset(0)
        assert torch.get_num_threads() == 2
    finally:
        torch.set_num_threads(before)
    with pytest.raises(InputError, match="threads='many'"):
        PushingConfig(threads="many")
