"""Videos of a push: one frame per recorded state, both views side by side, MP4 and GIF, written atomically."""

import imageio.v3 as iio
import numpy as np
import pytest

from mobipush.errors import InputError
from mobipush.experiments import run_episode
from mobipush.experiments.video import Clip, PlanLog, save_video
from mobipush.registry import ControllerRequest, default_registry
from mobipush.viz.video import EpisodeFilm, Shot, VideoConfig, write_video
from mobipush.world import Scenario
from tests._cli import run_cli


@pytest.fixture(scope="module")
def short_push():
    controller = default_registry().build("adaptive", ControllerRequest())
    plans = PlanLog(controller)
    from mobipush.core import EpisodeProtocol

    result = run_episode(controller, (1.0, 0.0), 0, Scenario(), EpisodeProtocol(timeout=3.0, rest_timeout=0.5),
                         observer=plans)
    return result, plans


def test_mp4_has_a_frame_per_state_and_both_views(tmp_path, short_push):
    result, plans = short_push
    config = VideoConfig(width=160, height=128)
    count = save_video([Clip(result, plans.plans)], Scenario(), tmp_path / "push.mp4", config)
    frames = iio.imread(tmp_path / "push.mp4", index=None)
    assert count == len(result.robot) == frames.shape[0]
    assert frames.shape[1:] == (128, 2 * 160, 3)
    assert not list(tmp_path.glob(".*tmp*"))  # the temporary file was renamed into place


def test_gif_is_half_size(tmp_path, short_push):
    result, plans = short_push
    config = VideoConfig(width=160, height=128, views=("top",))
    count = save_video([Clip(result, plans.plans)], Scenario(), tmp_path / "push.gif", config)
    frames = iio.imread(tmp_path / "push.gif", index=None)
    assert frames.shape[0] == count and frames.shape[1:3] == (64, 80)


def test_the_robot_moves_in_the_film_and_the_goal_is_drawn():
    config = VideoConfig(width=160, height=128, views=("top",))
    goal = (1.5, 0.0)
    with EpisodeFilm(Scenario(), config, center=(0.75, 0.0), extent=4.0) as film:
        first = film.frame(Shot(np.array([-0.5, 0, 0]), np.array([0.0, 0, 0]), goal, 0.0))
        later = film.frame(Shot(np.array([0.5, 0, 0]), np.array([1.0, 0, 0]), goal, 1.0))
    assert np.abs(first.astype(int) - later.astype(int)).sum() > 1000
    red = (first[..., 0] > 150) & (first[..., 1] < 80) & (first[..., 2] < 80)
    ys, xs = np.nonzero(red)
    assert len(xs) > 5 and abs(xs.mean() - (1.5 - 0.75 + 2.0) / 4.0 * 160) < 6  # the goal marker where it belongs


def test_bad_video_requests_are_refused(tmp_path):
    with pytest.raises(InputError, match=".mp4 or .gif"):
        write_video(iter([np.zeros((16, 16, 3), np.uint8)]), tmp_path / "x.avi")
    with pytest.raises(InputError, match="no frames"):
        write_video(iter([]), tmp_path / "x.mp4")
    assert not list(tmp_path.iterdir())
    with pytest.raises(InputError, match="views"):
        VideoConfig(views=("side",))


def test_push_cli_writes_the_video(tmp_path):
    proc = run_cli("push", "--goal", "1,0", "--controller", "adaptive", "--video", str(tmp_path / "p.gif"), "--json")
    assert proc.returncode == 0, proc.stderr
    frames = iio.imread(tmp_path / "p.gif", index=None)
    assert frames.shape[1:3] == (192, 512) and frames.shape[0] > 10
