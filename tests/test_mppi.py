import math
import warnings

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from mobipush.control import MPPI, MPPIConfig, MPPIConfigError, RobotNavigation, mppi_weights
from mobipush.control.mppi import savgol_matrix


def integrator(x, u):
    """x_{t+1} = x_t + u_t, a 1-D single integrator."""
    return x + u


def quadratic_to(target):
    def running(states, actions):
        return ((states - target) ** 2).sum(-1)

    return running


def test_update_rule_hand_computed_three_samples():
    # horizon 1, three samples with known noise: costs are (x0 + u)^2 with x0 = 0 and target 0
    cfg = MPPIConfig(samples=3, horizon=1, temperature=1.0, noise_sigma=(1.0,), dtype="float64")
    ctrl = MPPI(integrator, quadratic_to(0.0), None, [-10.0], [10.0], cfg)
    noise = torch.tensor([[[0.5]], [[-1.0]], [[2.0]]], dtype=torch.float64)
    ctrl._generator = None
    original_randn = torch.randn

    def fake_randn(*args, out=None, **kwargs):
        out.copy_(noise)
        return out

    torch.randn = fake_randn
    try:
        step = ctrl.step(np.array([0.0]))
    finally:
        torch.randn = original_randn
    costs = np.array([0.25, 1.0, 4.0])
    w = np.exp(-(costs - costs.min()))
    w /= w.sum()
    expected = float(w @ np.array([0.5, -1.0, 2.0]))
    assert step.command[0] == pytest.approx(expected, abs=1e-12)
    np.testing.assert_allclose(step.weights.numpy(), w, atol=1e-12)
    np.testing.assert_allclose(step.costs.numpy(), costs, atol=1e-12)


def test_weigh_moves_the_sequence_by_eq_4_6_from_costs_already_scored():
    """``MPPI.weigh`` is ``update`` without the scoring (what bench-mppi times as the weighting phase): the same
    hand-computed move; and no finite cost leaves the sequence as it was."""
    cfg = MPPIConfig(samples=3, horizon=1, temperature=1.0, noise_sigma=(1.0,), dtype="float64")
    ctrl = MPPI(integrator, quadratic_to(0.0), None, [-10.0], [10.0], cfg)
    noise = torch.tensor([[[0.5]], [[-1.0]], [[2.0]]], dtype=torch.float64)
    costs = torch.tensor([0.25, 1.0, 4.0], dtype=torch.float64)
    weights, valid = ctrl.weigh(costs, noise)
    w = np.exp(-(costs.numpy() - 0.25))
    w /= w.sum()
    assert valid and ctrl.U[0, 0].item() == pytest.approx(float(w @ np.array([0.5, -1.0, 2.0])), abs=1e-12)
    np.testing.assert_allclose(weights.numpy(), w, atol=1e-12)
    before = ctrl.U.clone()
    _, valid = ctrl.weigh(torch.full((3,), float("nan"), dtype=torch.float64), noise)
    assert not valid and torch.equal(ctrl.U, before)


def test_weights_handle_nan_and_inf_and_huge_costs():
    w, valid = mppi_weights(torch.tensor([1e30, float("nan"), 3.0, float("inf")]), 1.0, 1e9)
    assert valid and torch.isfinite(w).all() and w[2] == pytest.approx(1.0)
    w, valid = mppi_weights(torch.tensor([float("nan"), float("inf")]), 1.0, 1e9)
    assert not valid and torch.allclose(w, torch.tensor([0.5, 0.5]))


def test_all_invalid_costs_return_safe_command_with_warning():
    ctrl = MPPI(integrator, lambda s, a: torch.full(s.shape[:2], float("nan")), None, [0.1], [1.0],
                MPPIConfig(samples=8, horizon=4, noise_sigma=(0.5,)))
    with pytest.warns(RuntimeWarning, match="NaN or inf"):
        step = ctrl.step(np.array([0.0]))
    assert not step.valid and step.command[0] == pytest.approx(0.1)  # zero clipped into the bounds


def test_nan_state_is_rejected():
    ctrl = MPPI(integrator, quadratic_to(0.0), None, [-1.0], [1.0], MPPIConfig(samples=4, horizon=2, noise_sigma=(1,)))
    with pytest.raises(ValueError, match="NaN"):
        ctrl.step(np.array([float("nan")]))


def test_warm_start_shift():
    cfg = MPPIConfig(samples=4, horizon=4, noise_sigma=(1.0,))
    ctrl = MPPI(integrator, quadratic_to(0.0), None, [-5.0], [5.0], cfg, u_init=[0.25])
    ctrl.U = torch.tensor([[1.0], [2.0], [3.0], [4.0]])
    ctrl.shift()
    np.testing.assert_allclose(ctrl.U.numpy().ravel(), [2.0, 3.0, 4.0, 0.25])


@settings(max_examples=25, deadline=None)
@given(low=st.floats(-3, 0), width=st.floats(0.01, 3), sigma=st.floats(0.0, 10.0), x0=st.floats(-50, 50),
       seed=st.integers(0, 1000))
def test_bounds_always_respected(low, width, sigma, x0, seed):
    high = low + width
    cfg = MPPIConfig(samples=16, horizon=5, noise_sigma=(sigma, sigma), seed=seed, iterations=2, smoothing_window=3)
    ctrl = MPPI(lambda x, u: x + u, quadratic_to(100.0), None, [low, low], [high, high], cfg)
    for _ in range(3):
        step = ctrl.step(np.array([x0, -x0]))
        assert np.all(step.command >= low - 1e-6) and np.all(step.command <= high + 1e-6)
        acts = step.actions.numpy()
        assert acts.min() >= low - 1e-6 and acts.max() <= high + 1e-6


@settings(max_examples=25, deadline=None)
@given(low=st.floats(-2, 0), width=st.floats(0.05, 2), rate=st.floats(0.01, 0.5), sigma=st.floats(0.0, 5.0),
       previous=st.floats(-2, 2), seed=st.integers(0, 1000))
def test_rate_limited_samples_and_plans_stay_within_the_bounds_and_the_rate(low, width, rate, sigma, previous, seed):
    high = low + width
    cfg = MPPIConfig(samples=16, horizon=6, noise_sigma=(sigma, sigma), seed=seed, iterations=2, smoothing_window=5)
    ctrl = MPPI(lambda x, u: x + u, quadratic_to(100.0), None, [low, low], [high, high], cfg,
                u_init=[high, low], rate_limit=[rate, 2 * rate])
    for _ in range(3):
        ctrl.previous = torch.clamp(torch.tensor([previous, -previous]), ctrl.u_min, ctrl.u_max)
        start = ctrl.previous.numpy().copy()
        step = ctrl.step(np.array([0.0, 0.0]))
        for sequence in (step.actions.numpy(), step.solution[None]):
            assert sequence.min() >= low - 1e-6 and sequence.max() <= high + 1e-6
            steps = np.diff(np.concatenate([np.broadcast_to(start, (len(sequence), 1, 2)), sequence], axis=1), axis=1)
            assert np.all(np.abs(steps) <= np.array([rate, 2 * rate]) + 1e-6)


def test_rate_limit_projection_hand_computed():
    ctrl = MPPI(integrator, quadratic_to(0.0), None, [-1.0], [1.0], MPPIConfig(samples=1, horizon=4, noise_sigma=(1,)),
                rate_limit=[0.1])
    ctrl.previous = torch.tensor([0.2])
    projected = ctrl.limit_rate(torch.tensor([[[1.0], [1.0], [0.0], [0.35]]]))
    np.testing.assert_allclose(projected.numpy().ravel(), [0.3, 0.4, 0.3, 0.35], atol=1e-7)
    ctrl.reset()
    assert float(ctrl.previous) == 0.0  # a reset starts from rest
    with pytest.raises(MPPIConfigError, match="rate_limit"):
        MPPI(integrator, quadratic_to(0.0), None, [-1.0], [1.0], MPPIConfig(samples=1, horizon=2, noise_sigma=(1,)),
              rate_limit=[0.0])


def test_determinism_under_seed():
    def run(seed):
        ctrl = MPPI(integrator, quadratic_to(3.0), None, [-1.0], [1.0],
                    MPPIConfig(samples=32, horizon=5, noise_sigma=(0.5,), seed=seed))
        return [ctrl.command(np.array([0.0]))[0] for _ in range(3)]

    assert run(4) == run(4)
    assert run(4) != run(5)


def test_convex_toy_problem_converges_to_known_optimum():
    # min sum_t (x_t - 2)^2 + 0 over a single integrator from 0: optimum u_0 = 2, then u_t = 0
    cfg = MPPIConfig(samples=512, horizon=3, temperature=0.05, noise_sigma=(0.5,), iterations=8, dtype="float64")
    ctrl = MPPI(integrator, quadratic_to(2.0), None, [-5.0], [5.0], cfg)
    step = ctrl.step(np.array([0.0]))
    np.testing.assert_allclose(step.solution.ravel(), [2.0, 0.0, 0.0], atol=0.1)


def test_control_cost_and_terminal_cost_are_used():
    cfg = MPPIConfig(samples=256, horizon=2, temperature=0.1, noise_sigma=(1.0,), iterations=5)
    terminal = MPPI(integrator, lambda s, a: torch.zeros(s.shape[:2]), lambda x: ((x - 1.0) ** 2).sum(-1),
                    [-3.0], [3.0], cfg)
    sol = terminal.step(np.array([0.0])).solution.ravel()
    assert sol.sum() == pytest.approx(1.0, abs=0.15)


def test_savgol_matrix_preserves_polynomials():
    s = savgol_matrix(10, 5, 2)
    t = np.arange(10.0)
    np.testing.assert_allclose(s @ (t**2 - 3 * t), t**2 - 3 * t, atol=1e-9)


@pytest.mark.parametrize("kwargs,needle", [
    ({"samples": 0}, "samples"), ({"temperature": 0.0}, "temperature"), ({"noise_sigma": (-1.0,)}, "noise_sigma"),
    ({"smoothing_window": 4}, "smoothing_window"), ({"dtype": "float16"}, "dtype"), ({"device": "tpu9"}, "device"),
])
def test_bad_config_rejected(kwargs, needle):
    with pytest.raises(MPPIConfigError, match=needle):
        MPPIConfig(**kwargs)


def test_robot_navigation_reaches_goal_pose_in_simulated_world():
    from mobipush.world import FrictionVariability, Scenario, World

    world = World(Scenario(friction=FrictionVariability.none()))
    state = world.reset()
    goal = np.array([1.5, -0.8, -0.5])
    ctrl = RobotNavigation(goal).controller(MPPIConfig(samples=150, noise_sigma=(0.2, 0.5), temperature=0.5, seed=0))
    for _ in range(150):
        state = world.step(ctrl.command(state.robot))
        if np.hypot(*(state.robot[0:2] - goal[0:2])) < 0.1 and abs(state.robot[2] - goal[2]) < 0.3:
            break
    assert np.hypot(*(state.robot[0:2] - goal[0:2])) < 0.1
    assert abs(math.remainder(state.robot[2] - goal[2], 2 * math.pi)) < 0.3


def test_push_rollout_fast_path_matches_reference_step():
    from mobipush.control.push_dynamics import PushRollout, rollout_state, unicycle_trajectory
    from mobipush.models import GaussianEnsemble
    from mobipush.spec.robot import unicycle_velocity_step

    torch.manual_seed(0)
    model = GaussianEnsemble().double().eval()
    model.set_normalisation(torch.randn(12) * 0.1, torch.rand(12) + 0.5, torch.randn(6) * 0.01, torch.rand(6) * 0.01)
    rollout = PushRollout(model, matmul_dtype="float32")
    x0 = torch.tensor(rollout_state(np.array([-0.66, 0.05, 0.1, 0.2, 0.1]), np.array([0, 0, 0.05, 0.1, 0.01, 0.02])))
    actions = torch.rand(6, 20, 2, dtype=torch.float64) * torch.tensor([0.5, 1.0]) - torch.tensor([0.0, 0.5])
    with torch.no_grad():
        fast = rollout.rollout(x0, actions)
        x, ref = x0.expand(6, -1), []
        for t in range(20):
            x = rollout.step(x, actions[:, t])
            ref.append(x)
    torch.testing.assert_close(fast, torch.stack(ref, 1), atol=1e-9, rtol=0)
    # the closed-form robot trajectory equals repeated RK4 steps
    r = x0[0:5].expand(6, -1)
    for t in range(20):
        r = unicycle_velocity_step(r, actions[:, t])
    torch.testing.assert_close(unicycle_trajectory(x0[0:5], actions, 0.1)[:, -1], r, atol=1e-12, rtol=0)
    bf16 = PushRollout(model.float(), matmul_dtype="bfloat16").rollout(x0.float(), actions.float())
    assert (bf16[..., 5:7] - fast[..., 5:7].float()).abs().max() < 1e-3


def test_the_fused_rollout_loop_equals_the_plain_one_bit_for_bit():
    """The hand-fused loop (``PushRollout._rollout_mean``) is the plain loop's arithmetic in fewer kernels: the same
    states to the last bit, at sizes with and without a vector tail, from one start or one start per sample, in
    float32 and bfloat16 matmuls, and again on a second call (its kept buffers carry nothing over)."""
    from mobipush.control.push_dynamics import PushRollout, rollout_state
    from mobipush.models import default_model

    model = default_model()
    gen = torch.Generator().manual_seed(3)
    x0 = torch.tensor(rollout_state(np.array([-0.66, 0.05, 0.1, 0.3, 0.1]), np.array([0, 0.01, 0.2, 0.1, 0, 0.05])),
                      dtype=torch.float32)
    with torch.inference_mode(), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # a forced bfloat16 where it is emulated says so (slow)
        for dtype, sizes in (("float32", (1, 7, 150, 256, 1000)), ("bfloat16", (7, 150))):
            fused, plain = (PushRollout(model, matmul_dtype=dtype, fused_loop=f) for f in (True, False))
            for k in sizes:
                actions = torch.stack([torch.rand(k, 20, generator=gen) * 0.6,
                                       (torch.rand(k, 20, generator=gen) - 0.5) * 1.2], dim=-1)
                per_sample = x0.expand(k, 14) + 0.05 * torch.randn(k, 14, generator=gen)
                for start in (x0, per_sample):
                    expected = plain.rollout(start, actions)
                    assert torch.equal(fused.rollout(start, actions), expected), (dtype, k, start.dim())
                    assert torch.equal(fused.rollout(start, actions), expected), (dtype, k, "second call")
    assert not torch.equal(expected[:, :, 5:11], expected[:, :1, 5:11].expand_as(expected[:, :, 5:11]))  # it moved


def test_forward_pass_into_a_workspace_equals_the_allocating_one():
    """``forward_layers`` with a workspace (buffers kept, activations in place) gives the allocating pass's values
    bit for bit, for every activation, and its buffers are reused from call to call."""
    from mobipush.models import EnsembleConfig, GaussianEnsemble

    for activation in ("relu", "tanh", "sigmoid", "silu"):
        model = GaussianEnsemble(EnsembleConfig(activation=activation, layers=2, width=32)).eval()
        layers = model.folded_layers()
        x = torch.randn(64, 12, generator=torch.Generator().manual_seed(1))
        with torch.inference_mode():
            into = model.forward_layers(x, layers, True, layers.workspace(64))
            assert torch.equal(into, model.forward_layers(x, layers, True)), activation
            assert model.forward_layers(x * 2, layers, True, layers.workspace(64)).data_ptr() == into.data_ptr()


def test_trajectory_sampling_follows_one_member_per_sample_and_sub_ensembles_keep_theirs():
    from mobipush.control.push_dynamics import OBJECT, VARIANCE, PushRollout, rollout_state
    from mobipush.errors import InputError
    from mobipush.models import default_model
    from mobipush.models.analytical import QuasiStaticPushModel
    from mobipush.models.ensemble import sub_ensemble
    from mobipush.spec.objects import parse_object_spec

    model = default_model()
    first = sub_ensemble(model, 1)
    z = torch.randn(7, 12)
    torch.testing.assert_close(first.normalised_forward(z)[0][0], model.normalised_forward(z)[0][0])
    x0 = torch.tensor(rollout_state(np.array([-0.66, 0.05, 0.1, 0.3, 0.1]), np.zeros(6)), dtype=torch.float32)
    actions = torch.tensor([0.45, 0.2]).expand(6, 15, 2).contiguous()  # six equal command sequences
    with torch.no_grad():
        spread = PushRollout(model, matmul_dtype="float32", propagation="members").rollout(x0, actions)
        mean = PushRollout(model, matmul_dtype="float32").rollout(x0, actions)
        alone = PushRollout(first, matmul_dtype="float32").rollout(x0, actions)
    # sample k follows member k mod 3: samples 0 and 3 agree with each other and with member 0 alone
    torch.testing.assert_close(spread[0, :, OBJECT], alone[0, :, OBJECT], atol=1e-5, rtol=0)
    torch.testing.assert_close(spread[3], spread[0], atol=0, rtol=0)
    assert (spread[1, -1, 5:7] - spread[0, -1, 5:7]).abs().max() > 1e-4  # the members disagree
    # the mean moves every sample alike: to float32 GEMM rounding, which differs between rows of a matmul on some
    # CPUs (AVX2-only: rows 4-5 of 6 by 3.5e-7 after 15 steps), 300x below the members' spread asserted above
    assert (mean[:, -1, 5:7] - mean[0, -1, 5:7]).abs().max() < 1e-6 * 3
    torch.testing.assert_close(spread[..., VARIANCE], mean[..., VARIANCE])  # the cost sees the same variance
    with pytest.raises(InputError, match="members=4"):
        sub_ensemble(model, 4)
    with pytest.raises(InputError, match="needs an ensemble"):
        PushRollout(QuasiStaticPushModel(parse_object_spec("box")), propagation="members")
    with pytest.raises(InputError, match="propagation='sideways'"):
        PushRollout(model, propagation="sideways")


def test_moment_matching_draws_the_mixture_gaussian_reproducibly():
    """``moments`` propagation: each step's object change is the mixture mean plus its standard deviation (eq 3.5,
    all six dimensions) times fixed standard normal draws; sample i's draws do not depend on K or on batching."""
    from mobipush.control.push_dynamics import OBJECT, PushRollout, rollout_state
    from mobipush.errors import InputError
    from mobipush.models import default_model, ensemble_moments
    from mobipush.models.analytical import QuasiStaticPushModel
    from mobipush.models.interface import model_input
    from mobipush.spec.objects import parse_object_spec

    model = default_model()
    x0 = torch.tensor(rollout_state(np.array([-0.66, 0.05, 0.1, 0.3, 0.1]), np.zeros(6)), dtype=torch.float32)
    many = torch.tensor([0.45, 0.2]).expand(4000, 1, 2).contiguous()
    with torch.no_grad():
        rollout = PushRollout(model, matmul_dtype="float32", propagation="moments")
        first = rollout.rollout(x0, many)[:, 0, OBJECT]
        means, variances = model.shared_forward(model_input(x0[None, 0:5], x0[None, 5:11], many[:1, 0]))
        mu, var = ensemble_moments(means, variances)
    # one step from the object at rest in W = O: the change is the position, heading and velocities themselves
    torch.testing.assert_close(first.mean(dim=0), mu[0], atol=4 * var[0].sqrt().max().item() / 60, rtol=0)
    torch.testing.assert_close(first.var(dim=0), var[0], atol=0, rtol=0.1)
    noise = rollout.moment_noise(4000, 1, x0.device, torch.float32)
    torch.testing.assert_close(first, mu + var.sqrt() * noise[:, 0], atol=1e-5, rtol=1e-4)
    actions = torch.tensor([0.45, 0.2]).expand(6, 15, 2).contiguous()
    with torch.no_grad():
        six = PushRollout(model, matmul_dtype="float32", propagation="moments").rollout(x0, actions)
        again = PushRollout(model, matmul_dtype="float32", propagation="moments").rollout(x0, actions)
        three = PushRollout(model, matmul_dtype="float32", propagation="moments").rollout(x0, actions[:3])
        batched = PushRollout(model, matmul_dtype="float32", propagation="moments").rollout(
            x0, torch.cat([actions[:3], actions[:3]]), episode_samples=3)
        mean = PushRollout(model, matmul_dtype="float32").rollout(x0, actions)
    torch.testing.assert_close(again, six, atol=0, rtol=0)  # the same draws every time
    # Sample i's draws do not depend on K, and each episode of a batch rolls out as alone. Not bit for bit: float32
    # GEMM kernels sum in another order for another batch size, and which order depends on the instruction set.
    # Measured over K = 1..1000 against K = 1024 on an AVX2-only CPU: at most 8.4e-5 after 15 steps (state scale 0.6);
    # samples with other draws differ by 0.19-0.39, so 3e-4 still tells same draws from other draws 600x over.
    torch.testing.assert_close(three, six[:3], atol=3e-4, rtol=0)
    torch.testing.assert_close(batched[3:], batched[:3], atol=3e-4, rtol=0)
    assert (six[:, -1, 5:7] - six[0, -1, 5:7]).abs().max() > 1e-3  # equal commands, spread by the draws
    assert (six[:, -1, 5:7] - mean[:, -1, 5:7]).abs().max() > 1e-3
    with pytest.raises(InputError, match="needs an ensemble"):
        PushRollout(QuasiStaticPushModel(parse_object_spec("box")), propagation="moments")


def test_mppi_runs_on_cuda_when_present():
    if not torch.cuda.is_available():
        pytest.skip("no CUDA device on this machine")
    ctrl = MPPI(integrator, quadratic_to(1.0), None, [-1.0], [1.0],
                MPPIConfig(samples=64, horizon=4, noise_sigma=(0.5,), device="cuda"))
    assert np.isfinite(ctrl.command(np.array([0.0]))).all()


def test_no_warnings_in_normal_step():
    ctrl = MPPI(integrator, quadratic_to(1.0), None, [-1.0], [1.0], MPPIConfig(samples=8, horizon=3, noise_sigma=(1,)))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ctrl.step(np.array([0.0]))


def test_ensemble_moments_hand_computed():
    from mobipush.models import ensemble_moments

    means = torch.tensor([[1.0], [3.0]])  # two members
    variances = torch.tensor([[0.5], [1.5]])
    mu, var = ensemble_moments(means, variances)
    # eq 3.4: (1 + 3) / 2 = 2; eq 3.5: ((0.5 + 1) + (1.5 + 9)) / 2 - 4 = 2
    assert mu.item() == pytest.approx(2.0) and var.item() == pytest.approx(2.0)
