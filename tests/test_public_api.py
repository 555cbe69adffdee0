import numpy as np


def test_design_section_3_surface():
    import mobipush

    world = mobipush.World(mobipush.Scenario(obj="box", seed=0))
    s = world.reset(goal=(3.0, 0.0), robot_angle=0.0, object_angle=0.0, contact_offset=0.0)
    s = world.step((0.3, 0.0))
    assert s.robot.shape == (5,) and s.object.shape == (6,) and isinstance(s.time, float) and s.in_contact
    model = mobipush.models.default_model()
    ctrl = mobipush.control.PushingMPPI(model, mobipush.control.MPPIConfig(samples=150, horizon=20))
    cmd = ctrl.act(s, goal=(3.0, 0.0))
    assert isinstance(cmd, np.ndarray) and cmd.shape == (2,)
    assert 0.0 <= cmd[0] <= 0.5 and -0.5 <= cmd[1] <= 0.5
    assert type(mobipush.models.load(mobipush.core.asset_path("models/box-sim"))).__name__ == "GaussianEnsemble"
    # the documented call keeps the tuned settings; the thesis's are one call away
    assert ctrl.config.temperature == 0.5 and ctrl.config.noise_sigma == (0.2, 0.4) and ctrl.config.smoothing_window == 7
    thesis = mobipush.control.MPPIConfig.thesis()
    assert (thesis.samples, thesis.temperature, thesis.noise_sigma, thesis.smoothing_window) == (150, 2.0, (0.1, 2.0), 0)
    assert mobipush.control.PushingMPPI.thesis(model).config == thesis
    assert mobipush.PushState is mobipush.core.PushState


def test_baselines_and_experiments_are_public():
    import mobipush

    assert mobipush.control.AdaptivePushing.__name__ == "AdaptivePushing"
    assert mobipush.control.SACPushing.__name__ == "SACPushing"
    assert set(mobipush.experiments.BUILTIN_SUITES) == {"free", "objects", "real-profile", "clutter-turn", "clutter-detour",
                                                        "clutter-gap", "thesis-detour", "thesis-lab", "poses"}
    assert callable(mobipush.experiments.run_suite)
