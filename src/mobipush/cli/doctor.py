"""``mobipush doctor``: what this installation can do (ROS 1, ROS 2, Ray, CUDA, EGL rendering, ffmpeg, the
Foxglove live view) and the fix for each part that is missing."""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
from collections.abc import Callable
from typing import Annotated

import typer

from mobipush.cli.app import command
from mobipush.cli.common import emit_json

_EGL_PROBE = """
import os
os.environ.setdefault("MUJOCO_GL", "egl")
import mujoco
model = mujoco.MjModel.from_xml_string("<mujoco><worldbody><geom size='1'/></worldbody></mujoco>")
with mujoco.Renderer(model, 16, 16) as renderer:
    renderer.update_scene(mujoco.MjData(model))
    renderer.render()
"""


def _ros1() -> str | None:
    from mobipush.ros.stack import ros_available

    return ros_available()


def _ros2() -> str | None:
    from mobipush.ros.stack2 import ros2_available

    return ros2_available()


def _module(name: str, fix: str) -> Callable[[], str | None]:
    def probe() -> str | None:
        return None if importlib.util.find_spec(name) is not None else f"{name} is not installed: {fix}"
    return probe


def _cuda() -> str | None:
    import torch

    if torch.cuda.is_available():
        return None
    return (f"torch {torch.__version__} sees no CUDA device (a CPU build, or no GPU here); every command runs on the "
            "CPU, and --device cuda is refused")


def _egl() -> str | None:
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    probe = subprocess.run([sys.executable, "-c", _EGL_PROBE], capture_output=True, text=True, env=env, timeout=120)
    if probe.returncode == 0:
        return None
    last = (probe.stderr.strip().splitlines() or ["no output"])[-1]
    return f"MuJoCo cannot render headless ({last}): apt-get install libegl1 libgl1, and MUJOCO_GL=egl"


def _ffmpeg() -> str | None:
    try:
        import imageio_ffmpeg

        imageio_ffmpeg.get_ffmpeg_exe()
    except Exception as err:  # imageio-ffmpeg raises RuntimeError when its binary is missing
        return f"no ffmpeg for videos ({err}): pip install imageio-ffmpeg, or put ffmpeg on PATH"
    return None


CHECKS: dict[str, tuple[str, Callable[[], str | None]]] = {
    "ros2": ("ROS 2 Jazzy nodes (rclpy)", _ros2),
    "ros1": ("ROS 1 nodes (legacy)", _ros1),
    "rosbags": ("bag import and MCAP (rosbags)", _module("rosbags", 'pip install -e ".[ros]"')),
    "foxglove": ("Foxglove live view", _module("foxglove", 'pip install -e ".[all]"')),
    "ray": ("Ray backend for bench", _module("ray", 'pip install -e ".[ray]"')),
    "cuda": ("CUDA device", _cuda),
    "egl": ("headless rendering (videos, GIFs)", _egl),
    "ffmpeg": ("MP4 videos (ffmpeg)", _ffmpeg),
}
"""Name -> (what it enables, a probe returning None when usable, else the problem and its fix)."""


def run_checks(names: list[str] | None = None) -> dict[str, dict]:
    """Each check's ``usable`` and, where not, ``fix``."""
    results = {}
    for name in names or list(CHECKS):
        what, probe = CHECKS[name]
        try:
            problem = probe()
        except Exception as err:  # a probe that breaks says so instead of stopping the others
            problem = f"the check failed: {type(err).__name__}: {err}"
        results[name] = {"what": what, "usable": problem is None, **({"fix": problem} if problem else {})}
    return results


@command("doctor", "run")
def doctor(
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
) -> None:
    """Say what this installation can do (ROS 2, ROS 1, bags, live view, Ray, CUDA, rendering, ffmpeg) and how
    to get each missing part. Exit 0 either way: a missing optional part is not an error."""
    import torch

    from mobipush import __version__

    results = run_checks()
    if as_json:
        emit_json({"mobipush": __version__, "python": sys.version.split()[0], "torch": torch.__version__,
                   "checks": results})
        return
    typer.echo(f"mobipush {__version__}, Python {sys.version.split()[0]}, torch {torch.__version__}")
    for name, result in results.items():
        mark = "ok     " if result["usable"] else "missing"
        typer.echo(f"  {mark} {name:8s} {result['what']}" + ("" if result["usable"] else f"\n          {result['fix']}"))
