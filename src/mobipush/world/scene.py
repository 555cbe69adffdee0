"""MJCF for a pushing scene, generated from a :class:`Scenario`.

Solver choices (documented in the README):

* ``timestep`` 4 ms, 25 physics steps per 0.1 s control period. Box corners on the floor and the
  bumper contact stay stable and the world still runs far faster than real time.
* ``integrator="implicitfast"``: the velocity actuators are stiff dampers (``kv`` in the thousands);
  implicit integration of their damping keeps them stable at this step where Euler would not be.
* ``cone="elliptic"`` with ``impratio=10``: elliptic friction cones give isotropic Coulomb friction
  (pyramidal cones bias sliding direction) and a high impratio makes frictional constraints hard, so a
  box sticks when it should and slides at the right force instead of creeping.
* Contacts are explicit ``<pair>`` elements only. The friction of each pair is then exactly the
  coefficient we set (no max-of-two-geoms rule) and can be changed while the episode runs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mobipush.spec.objects import ObjectSpec
from mobipush.spec.robot import PLATE_DEPTH, RobotGeometry
from mobipush.world.scenario import Scenario

ROBOT_BODY = "robot"
OBJECT_BODY = "object"
CHASSIS_GEOM = "chassis"
BUMPER_GEOM = "bumper"
OBJECT_GEOM = "object"
FLOOR_GEOM = "floor"
GOAL_SITE = "goal"
OBJECT_FLOOR_PAIR = "object_floor"
OBSTACLE_PREFIX = "obstacle_"
OBSTACLE_GROUP, FLOOR_GROUP, MOVING_GROUP = 0, 1, 2
"""MuJoCo geom groups (all rendered): the simulated LiDAR sees only the obstacles' group, not the floor, the
robot or the pushed object."""

DRIVE_KV = 4000.0  # N per m/s: tracking error of ~3 mm/s against a 12 N push
LATERAL_KV = 4000.0  # N per m/s: holds sideways slip under 1 cm/s
TURN_KV = 1500.0  # N m per rad/s
BUMPER_Z = (0.05, 0.45)
CHASSIS_HEIGHT = (0.10, 0.40)


@dataclass(frozen=True)
class SceneNames:
    """Names of the obstacle geoms in a generated scene."""

    obstacles: tuple[str, ...]


def _bumper_mesh_vertices(robot: RobotGeometry) -> np.ndarray:
    """Vertices ``(N, 3)`` of the bumper: a circular segment of radius r spanning the chassis width.

    Its convex hull (what MuJoCo collides) is bounded in front by the arc, so contacts see a round bumper.
    """
    outline = robot.bumper_outline()
    bottom = np.column_stack([outline, np.full(len(outline), BUMPER_Z[0])])
    top = np.column_stack([outline, np.full(len(outline), BUMPER_Z[1])])
    return np.concatenate([bottom, top])


def _bumper_asset(robot: RobotGeometry) -> str:
    """A round bumper's mesh (none for a flat plate)."""
    if robot.bumper == "flat":
        return ""
    verts = " ".join(f"{v:.5f}" for v in _bumper_mesh_vertices(robot).ravel())
    return f'<mesh name="bumper" vertex="{verts}"/>'


def _bumper_geom(robot: RobotGeometry) -> str:
    """The bumper: the round one's mesh, or a flat plate (a thin box) whose front is ``bumper_reach`` ahead."""
    look = f'mass="1" group="{MOVING_GROUP}" rgba="0.15 0.15 0.15 1"'
    if robot.bumper == "round":
        return f'<geom name="{BUMPER_GEOM}" type="mesh" mesh="bumper" {look}/>'
    size = f"{0.5 * PLATE_DEPTH} {0.5 * robot.plate_width} {0.5 * (BUMPER_Z[1] - BUMPER_Z[0])}"
    pos = f"{robot.bumper_reach - 0.5 * PLATE_DEPTH} 0 {0.5 * (BUMPER_Z[0] + BUMPER_Z[1])}"
    return f'<geom name="{BUMPER_GEOM}" type="box" pos="{pos}" size="{size}" {look}/>'


def _object_geom(spec: ObjectSpec) -> str:
    if spec.kind == "box":
        size = f"{spec.width / 2} {spec.length / 2} {spec.height / 2}"
        return (f'<geom name="{OBJECT_GEOM}" type="box" size="{size}" mass="{spec.mass}" group="{MOVING_GROUP}" '
                'rgba="0.85 0.55 0.2 1"/>')
    size = f"{spec.radius} {spec.height / 2}"
    return (f'<geom name="{OBJECT_GEOM}" type="cylinder" size="{size}" mass="{spec.mass}" group="{MOVING_GROUP}" '
            'rgba="0.2 0.5 0.85 1"/>')


def _pair(g1: str, g2: str, mu: float, name: str | None = None) -> str:
    label = f' name="{name}"' if name else ""
    return f'<pair{label} geom1="{g1}" geom2="{g2}" condim="3" friction="{mu} {mu} 0.005 0.0001 0.0001"/>'


def build_mjcf(scenario: Scenario) -> tuple[str, SceneNames]:
    """Return the MJCF text of the scene and the names of its obstacle geoms."""
    robot = scenario.robot
    spec = scenario.physical_spec
    chassis_half = (0.5 * robot.chassis_length, 0.5 * robot.width, 0.5 * (CHASSIS_HEIGHT[1] - CHASSIS_HEIGHT[0]))
    chassis_z = 0.5 * (CHASSIS_HEIGHT[0] + CHASSIS_HEIGHT[1])
    obstacle_names = tuple(f"{OBSTACLE_PREFIX}{i}" for i in range(len(scenario.obstacles)))
    obstacles = "\n".join(
        f'<geom name="{n}" type="box" pos="{o.center[0]} {o.center[1]} {o.height / 2}" '
        f'size="{o.size[0] / 2} {o.size[1] / 2} {o.height / 2}" euler="0 0 {o.yaw}" rgba="0.4 0.4 0.45 1"/>'
        for n, o in zip(obstacle_names, scenario.obstacles)
    )
    mu = spec.friction
    pairs = [
        _pair(OBJECT_GEOM, FLOOR_GEOM, mu, OBJECT_FLOOR_PAIR),
        _pair(OBJECT_GEOM, BUMPER_GEOM, scenario.bumper_friction),
        _pair(OBJECT_GEOM, CHASSIS_GEOM, scenario.bumper_friction),
    ]
    for n in obstacle_names:
        pairs += [_pair(OBJECT_GEOM, n, 0.3), _pair(CHASSIS_GEOM, n, 0.3), _pair(BUMPER_GEOM, n, 0.3)]
    contacts = "\n    ".join(pairs)
    xml = f"""
<mujoco model="mobipush">
  <compiler angle="radian"/>
  <option timestep="{scenario.timestep}" integrator="implicitfast" cone="elliptic" impratio="10"/>
  <visual>
    <global offwidth="1024" offheight="1024"/>
    <quality shadowsize="0"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.3 0.3 0.3" specular="0 0 0"/>
  </visual>
  <default>
    <geom contype="0" conaffinity="0"/>
  </default>
  <asset>
    {_bumper_asset(robot)}
    <texture name="grid" type="2d" builtin="checker" rgb1="0.93 0.93 0.93" rgb2="0.85 0.85 0.85"
             width="512" height="512"/>
    <material name="grid" texture="grid" texrepeat="1 1" texuniform="true"/>
  </asset>
  <worldbody>
    <light directional="true" pos="0 0 10" dir="0 0 -1" diffuse="0.4 0.4 0.4"/>
    <site name="{GOAL_SITE}" pos="3 0 0.005" size="0.05 0.005" type="cylinder" rgba="0.9 0.1 0.1 0.8"/>
    <geom name="{FLOOR_GEOM}" type="plane" size="30 30 0.1" material="grid" group="{FLOOR_GROUP}"/>
    <camera name="top" pos="2.5 0 20" projection="orthographic" fovy="8"/>
    <body name="{ROBOT_BODY}">
      <joint name="robot_x" type="slide" axis="1 0 0"/>
      <joint name="robot_y" type="slide" axis="0 1 0"/>
      <joint name="robot_yaw" type="hinge" axis="0 0 1"/>
      <geom name="{CHASSIS_GEOM}" type="box" pos="{-robot.chassis_offset} 0 {chassis_z}"
            size="{chassis_half[0]} {chassis_half[1]} {chassis_half[2]}" mass="{robot.mass}" group="{MOVING_GROUP}"
            rgba="0.85 0.7 0.1 1"/>
      {_bumper_geom(robot)}
      <site name="base" pos="0 0 0"/>
    </body>
    <body name="{OBJECT_BODY}" pos="0 0 {spec.height / 2}">
      <freejoint name="object"/>
      {_object_geom(spec)}
    </body>
    {obstacles}
  </worldbody>
  <contact>
    {contacts}
  </contact>
  <actuator>
    <velocity name="drive" site="base" gear="1 0 0 0 0 0" kv="{DRIVE_KV}"/>
    <velocity name="lateral" site="base" gear="0 1 0 0 0 0" kv="{LATERAL_KV}"/>
    <velocity name="turn" joint="robot_yaw" kv="{TURN_KV}"/>
  </actuator>
</mujoco>
"""
    return xml, SceneNames(obstacles=obstacle_names)
