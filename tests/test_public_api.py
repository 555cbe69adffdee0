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
    assert type(mobipush.models.load(mobipush.models.workflow.DEFAULT_MODEL_DIR)).__name__ == "GaussianEnsemble"


def test_baselines_and_experiments_are_public():
    import mobipush

    assert mobipush.control.AdaptivePushing.__name__ == "AdaptivePushing"
    assert mobipush.control.SACPushing.__name__ == "SACPushing"
    assert set(mobipush.experiments.BUILTIN_SUITES) == {"free", "objects", "real-profile"}
    assert callable(mobipush.experiments.run_suite)
