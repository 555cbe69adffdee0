"""benchmarks/plan_optimism.py: the plan-optimism bookkeeping by hand, and its checks of bad input."""

import pytest
from conftest import load_benchmark

optimism = load_benchmark("plan_optimism")


def test_optimism_by_band_by_hand():
    now = [0.30, 0.25, 0.15, 0.10, 0.05]
    predicted = [0.20, 0.20, 0.10, 0.05, 0.02]
    realized = [0.30, 0.25, 0.15, 0.10, 0.05, 0.04, 0.03]
    rows = optimism.optimism_by_band(now, predicted, realized, ahead=2)
    assert [r["band"] for r in rows] == [[0.2, 0.4], [0.09, 0.2], [0.0, 0.09]]
    assert [r["plans"] for r in rows] == [2, 2, 1]
    # plan 0 predicted 0.20 two steps on, the object was at 0.15: 5 cm better than promised (negative optimism)
    assert [r["optimism"] for r in rows] == pytest.approx([-0.075, -0.03, 0.01])
    assert [r["progress"] for r in rows] == pytest.approx([0.15, 0.08, 0.02])
    # plans too close to the push's end to be checked are left out
    later = optimism.optimism_by_band(now, predicted, realized, ahead=3)
    assert [r["plans"] for r in later] == [2, 2]


def test_summary_pools_pushes_weighted_by_their_plans():
    one = {"now": [0.3], "predicted": [0.2], "realized": [0.3, 0.25], "accuracy": 0.05, "stop_reason": "arrived"}
    two = {"now": [0.3, 0.3], "predicted": [0.2, 0.2], "realized": [0.3, 0.3, 0.15], "accuracy": 0.11,
           "stop_reason": "stalled"}
    summary = optimism.summarize([one, two], ahead=1)
    assert summary["stalled"] == 1 and summary["accuracy"] == pytest.approx(0.08)
    (band,) = summary["bands"]  # optimism +0.05 (one plan) and +0.10, +(-0.05) (two plans): mean of three
    assert band["plans"] == 3 and band["optimism"] == pytest.approx((0.05 + 0.10 - 0.05) / 3)


def test_bad_input_is_named_before_any_push():
    with pytest.raises(SystemExit, match="c5_overshoot"):
        optimism.main(["--weight", "c5_overshoot=lots"])
    with pytest.raises(SystemExit, match="lacks"):
        optimism.main(["--weight", "no_such_weight=1"])
    with pytest.raises(SystemExit, match="MPPIConfig lacks"):
        optimism.main(["--mppi", "lambda=1"])
    with pytest.raises(SystemExit, match="temperature"):
        optimism.main(["--mppi", "temperature=-1"])
    with pytest.raises(SystemExit, match="--ahead 40"):
        optimism.main(["--ahead", "40"])
    with pytest.raises(SystemExit, match="PushingConfig lacks"):
        optimism.main(["--pushing", "spread=1"])
    with pytest.raises(SystemExit, match="member_cost='best'"):
        optimism.main(["--pushing", 'member_cost="best"'])


def test_emulated_bfloat16_rounds_as_the_native_bfloat16_forward_pass():
    """--emulate-bfloat16 against the CPU's own bfloat16 forward pass (emulated by oneDNN on AVX2, native on AMX),
    for both stacks: bfloat16 values, equal in nine elements of ten and otherwise a few units in bfloat16's last
    place apart (sums in another order, carried through the layers): measured, the mean difference is 1/1000 of
    the difference from float32."""
    import torch

    from mobipush.models import default_model
    from mobipush.models.interface import LayerStack

    low, high = default_model().input_bounds()
    z = low + (high - low) * torch.rand(256, 12, generator=torch.Generator().manual_seed(0))
    for stack in optimism.BF16_STACKS:
        model = default_model()
        float32 = model.folded_layers(None)
        native_stack = model.folded_layers(torch.bfloat16) if stack == "normalised" else LayerStack(
            [w.to(torch.bfloat16) for w in float32.weights], [b.to(torch.bfloat16) for b in float32.biases])
        with torch.no_grad():
            full = model.forward_layers(z, float32, True)
            native = model.forward_layers(native_stack.take(z), native_stack, True).float()
            optimism.emulate_bfloat16(model, stack)
            emulated = model.forward_layers(z, float32, True)
        assert torch.equal(emulated, emulated.to(torch.bfloat16).float()), stack  # bfloat16 values
        assert float((emulated == native).float().mean()) > 0.9, stack
        assert float((emulated - native).abs().mean()) < 0.01 * float((full - native).abs().mean()), stack
    with pytest.raises(optimism.InputError, match="stack='half'"):
        optimism.emulate_bfloat16(default_model(), "half")
