"""The simulated pushing world: a MuJoCo scene stepped at the 0.1 s control period."""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from mobipush.core.state import CONTROL_PERIOD, PushState
from mobipush.errors import InputError
from mobipush.geometry import point_in_frame, wrap_angle
from mobipush.world.scenario import FrictionProcess, Scenario
from mobipush.world.scene import (
    BUMPER_GEOM,
    CHASSIS_GEOM,
    GOAL_SITE,
    OBJECT_BODY,
    OBJECT_FLOOR_PAIR,
    OBJECT_GEOM,
    OBSTACLE_GROUP,
    ROBOT_BODY,
    build_mjcf,
)

CONTACT_GAP = 0.05
"""A gap between bumper and object above this [m] counts as off the bumper (design.md section 2)."""
PLACEMENT_GAP = 0.001
"""Gap left between bumper and object when an episode starts [m]."""
_DISTANCE_PROBE = 1.0
FRICTION_PATCH_SPAN = (0.3, 0.7)
"""The ``friction_patch`` fault's strip: from this fraction to that of the way from the object's start to the goal."""
FRICTION_PATCH_HALF_WIDTH = 2.0
"""... and this far to either side of that line [m]."""


@dataclass(frozen=True)
class LidarConfig:
    """A 2D laser scanner on the robot (a Husky's LiDAR): it sees obstacles, not the robot or the object.

    Args:
        beams: rays over the field of view.
        max_range: [m]; beams without a return within it report ``inf``.
        fov: field of view [rad], centred on the robot's heading.
        height: above the floor [m].
        noise_std: Gaussian range noise [m], from the world's noise stream.
    """

    beams: int = 360
    max_range: float = 10.0
    fov: float = 2 * math.pi
    height: float = 0.3
    noise_std: float = 0.0

    def __post_init__(self) -> None:
        if not (isinstance(self.beams, int) and self.beams >= 1):
            raise InputError(f"lidar beams={self.beams!r} must be a positive integer")
        for name in ("max_range", "fov", "height"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) > 0):
                raise InputError(f"lidar {name}={getattr(self, name)} must be positive")
        if not (math.isfinite(self.noise_std) and self.noise_std >= 0):
            raise InputError(f"lidar noise_std={self.noise_std} must be >= 0")

    def angles(self) -> np.ndarray:
        """Beam angles ``(beams,)`` in the robot frame [rad]."""
        if self.fov >= 2 * math.pi - 1e-9:
            return np.linspace(-math.pi, math.pi, self.beams, endpoint=False)
        return np.linspace(-0.5 * self.fov, 0.5 * self.fov, self.beams)


class WorldInputError(InputError):
    """A bad command or reset argument (NaN, wrong shape, out of range); the message names it."""


def _finite_vector(name: str, value, size: int) -> np.ndarray:
    arr = np.asarray(value, dtype=float).reshape(-1)
    if arr.shape != (size,) or not np.all(np.isfinite(arr)):
        raise WorldInputError(f"{name} must be {size} finite numbers, got {value!r}")
    return arr


class World:
    """A MuJoCo pushing world built from a :class:`Scenario`.

    Example::

        world = World(Scenario(obj="box", seed=0))
        s = world.reset(goal=(3.0, 0.0), robot_angle=0.0, object_angle=0.0, contact_offset=0.0)
        s = world.step((0.3, 0.0))
    """

    def __init__(self, scenario: Scenario | None = None):
        self.scenario = scenario if scenario is not None else Scenario()
        xml, names = build_mjcf(self.scenario)
        self.model = mujoco.MjModel.from_xml_string(xml)
        self.data = mujoco.MjData(self.model)
        self._ids = _SceneIds(self.model, names.obstacles)
        self._rng = np.random.default_rng(self.scenario.seed)
        self._noise_rng = np.random.default_rng(self.scenario.seed + 1)
        self._friction = FrictionProcess(self.spec.friction, self.scenario.friction, self._rng)
        self._target = np.zeros(2)
        self._goal = np.zeros(2)
        self._fromto = np.zeros(6)
        self._time = 0.0
        self._period_start_time = 0.0
        self._substeps_done = 0
        self._state: PushState | None = None
        self._start = np.zeros(2)
        self._friction_factor = 1.0
        self._shoved = False

    # ------------------------------------------------------------------ properties
    @property
    def spec(self):
        """The object's :class:`~mobipush.spec.objects.ObjectSpec` as simulated (with the mass and friction faults)."""
        return self.scenario.physical_spec

    @property
    def limits(self):
        """The :class:`~mobipush.spec.robot.LimitProfile` commands are clipped to."""
        return self.scenario.limit_profile

    @property
    def control_dt(self) -> float:
        """Control period [s]."""
        return CONTROL_PERIOD

    @property
    def sim_dt(self) -> float:
        """Physics step [s]."""
        return float(self.model.opt.timestep)

    @property
    def substeps(self) -> int:
        return int(round(self.control_dt / self.sim_dt))

    @property
    def state(self) -> PushState:
        if self._state is None:
            raise RuntimeError("World.reset() must be called before the state is read")
        return self._state

    # ------------------------------------------------------------------ episode
    def reset(
        self,
        goal: tuple[float, float] = (3.0, 0.0),
        robot_angle: float = 0.0,
        object_angle: float = 0.0,
        contact_offset: float = 0.0,
        seed: int | None = None,
        object_position: tuple[float, float] = (0.0, 0.0),
    ) -> PushState:
        """Start an episode: object at ``object_position`` (the origin by default), robot behind it with the
        bumper touching it.

        Args:
            goal: goal of the object centre in W [m].
            robot_angle: theta_r [rad].
            object_angle: theta_o [rad].
            contact_offset: O_y_r, the robot centre's y in the object frame [m]; within +-L/2.
            seed: reseeds friction and noise for this episode; by default the world's own stream goes on.
            object_position: the object centre in W [m] (data collection places it anywhere).
        """
        self._goal = _finite_vector("goal", goal, 2)
        angles = _finite_vector("reset angles", (robot_angle, object_angle, contact_offset), 3)
        half_face = 0.5 * self.spec.face_length
        if abs(angles[2]) > half_face + 1e-9:
            raise WorldInputError(f"contact_offset={contact_offset} outside the pushed face +-{half_face:.3f} m")
        if seed is not None:
            self._rng = np.random.default_rng(seed)
            self._noise_rng = np.random.default_rng(seed + 1_000_003)
        self._friction = FrictionProcess(self.spec.friction, self.scenario.friction, self._rng)
        mujoco.mj_resetData(self.model, self.data)
        self.model.site_pos[self._ids.goal_site, 0:2] = self._goal
        origin = _finite_vector("object_position", object_position, 2)
        self._set_object_pose(float(origin[0]), float(origin[1]), float(angles[1]))
        self._place_robot_in_contact(float(angles[0]), float(angles[1]), float(angles[2]), origin)
        self._start = origin.copy()
        self._shoved = False
        self._friction_factor = self._patch_factor()
        self._set_friction(self._friction.value)
        self._target = np.zeros(2)
        self._time = self._period_start_time = 0.0
        self._substeps_done = 0
        mujoco.mj_forward(self.model, self.data)
        self._state = self._read_state()
        return self._state

    def step(self, command) -> PushState:
        """Apply ``command = (v, omega)`` for one control period and return the new state.

        The command is clipped to the velocity bounds and approached within the acceleration bounds.
        """
        return self.advance(command, self.substeps)

    def advance(self, command, substeps: int) -> PushState:
        """Apply ``command`` for ``substeps`` physics steps (``substeps * sim_dt`` seconds) and return the state.

        :meth:`step` is ``advance(command, substeps)``; a simulated lab (:mod:`mobipush.ros.sim_lab`) advances
        in shorter slices to publish motion-capture poses between control periods. The friction drift moves
        on once per whole control period of simulated time, so slicing a period does not change it.
        """
        if self._state is None:
            raise RuntimeError("World.reset() must be called before World.step()")
        if not (isinstance(substeps, int | np.integer) and substeps >= 1):
            raise WorldInputError(f"substeps={substeps} must be a positive integer")
        cmd = self.limits.clip_command(_finite_vector("command", command, 2))
        dt = self.sim_dt
        max_dv, max_dw = self.limits.accel_bounds * dt
        v, w = float(self._target[0]), float(self._target[1])
        ctrl, ids = self.data.ctrl, self._ids
        ctrl[ids.lateral] = 0.0
        remaining = int(substeps)
        while remaining and (v != cmd[0] or w != cmd[1]):  # ramp within the acceleration bounds
            v += min(max(cmd[0] - v, -max_dv), max_dv)
            w += min(max(cmd[1] - w, -max_dw), max_dw)
            ctrl[ids.drive], ctrl[ids.turn] = v, w
            mujoco.mj_step(self.model, self.data)
            remaining -= 1
        if remaining:  # command reached: hold it for the rest of the slice
            mujoco.mj_step(self.model, self.data, nstep=remaining)
        self._target = np.array([v, w])
        self._substeps_done += int(substeps)
        periods, self._substeps_done = divmod(self._substeps_done, self.substeps)
        self._time = self._period_start_time + self._substeps_done * dt
        for _ in range(periods):
            self._period_start_time += self.control_dt
            self._time = self._period_start_time + self._substeps_done * dt
            self._friction.advance(self.control_dt)
            self._friction_factor = self._patch_factor()
            self._set_friction(self._friction.value)
            self._apply_shove()
        self._state = self._read_state()
        return self._state

    @property
    def friction(self) -> float:
        """The object-floor friction coefficient now (its drift, and a ``friction_patch`` under the object)."""
        return self._friction.value * self._friction_factor

    def shove(self, impulse) -> None:
        """Give the object a horizontal impulse ``(Jx, Jy)`` in W [N s] (its velocity changes by J / m)."""
        j = _finite_vector("impulse", impulse, 2)
        v = self._ids.object_v
        self.data.qvel[v : v + 2] += j / self.spec.mass

    def _path_frame(self) -> tuple[np.ndarray, float]:
        """Unit vector from the object's start towards the goal, and that distance [m]."""
        line = self._goal - self._start
        length = float(np.hypot(*line))
        return (line / length if length > 0 else np.array([1.0, 0.0])), length

    def _patch_factor(self) -> float:
        """The ``friction_patch`` factor where the object is now (1 outside the strip or without the fault)."""
        faults = self.scenario.faults
        if faults is None or faults.friction_patch is None:
            return 1.0
        u, length = self._path_frame()
        q = self._ids.object_q
        rel = self.data.qpos[q : q + 2] - self._start
        along, across = float(rel @ u), float(rel[1] * u[0] - rel[0] * u[1])
        lo, hi = FRICTION_PATCH_SPAN
        inside = lo * length <= along <= hi * length and abs(across) <= FRICTION_PATCH_HALF_WIDTH
        return faults.friction_patch if inside else 1.0

    def _apply_shove(self) -> None:
        """The ``shove`` fault: once, at the end of the first period in which the object has come half way."""
        faults = self.scenario.faults
        if faults is None or not faults.shove or self._shoved:
            return
        u, length = self._path_frame()
        q = self._ids.object_q
        if float(np.hypot(*(self.data.qpos[q : q + 2] - self._goal))) <= 0.5 * length:
            self._shoved = True
            self.shove(faults.shove * np.array([-u[1], u[0]]))

    def scan(self, lidar: LidarConfig | None = None) -> tuple[np.ndarray, np.ndarray]:
        """A 2D laser scan from the robot's centre: beam angles in R ``(B,)`` and ranges ``(B,)`` [m]
        (``inf`` without a return), as a ``sensor_msgs/LaserScan`` holds them."""
        if self._state is None:
            raise RuntimeError("World.reset() must be called before World.scan()")
        lidar = lidar or LidarConfig()
        angles = lidar.angles()
        theta = float(self.data.qpos[self._ids.robot_yaw_q])
        origin = np.array([self.data.qpos[self._ids.robot_x_q], self.data.qpos[self._ids.robot_y_q], lidar.height])
        directions = np.stack([np.cos(theta + angles), np.sin(theta + angles), np.zeros_like(angles)], axis=1)
        groups = np.zeros(6, dtype=np.uint8)
        groups[OBSTACLE_GROUP] = 1
        geom = np.zeros(len(angles), dtype=np.int32)
        dist = np.zeros(len(angles))
        mujoco.mj_multiRay(self.model, self.data, origin, directions.reshape(-1), groups, 1, -1, geom, dist, None,
                           len(angles), lidar.max_range)
        ranges = np.where((geom >= 0) & (dist >= 0) & (dist < lidar.max_range), dist, np.inf)
        if lidar.noise_std > 0:
            ranges = ranges + self._noise_rng.normal(0.0, lidar.noise_std, len(ranges))
        return angles, ranges

    def lateral_velocity(self) -> float:
        """The robot's sideways velocity in R [m/s] (zero for an ideal non-holonomic base)."""
        qv = self.data.qvel
        th = self.data.qpos[self._ids.robot_yaw_q]
        return float(-math.sin(th) * qv[self._ids.robot_x_v] + math.cos(th) * qv[self._ids.robot_y_v])

    # ------------------------------------------------------------------ internals
    def _set_friction(self, mu: float) -> None:
        self.model.pair_friction[self._ids.object_floor_pair, 0:2] = mu * self._friction_factor

    def display(self, robot_pose, object_pose, goal=None) -> None:
        """Place the robot and the object at ``(x, y, theta)`` poses (and the goal marker at ``goal``) for a
        picture (a replay, a video), without stepping the physics or changing the episode's state."""
        robot = _finite_vector("robot pose", robot_pose, 3)
        obj = _finite_vector("object pose", object_pose, 3)
        self._set_robot_pose(*map(float, robot))
        self._set_object_pose(*map(float, obj))
        if goal is not None:
            self.model.site_pos[self._ids.goal_site, 0:2] = _finite_vector("goal", goal, 2)
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_camlight(self.model, self.data)  # cameras follow the model's (possibly moved) camera poses

    def _set_object_pose(self, x: float, y: float, theta: float) -> None:
        q = self._ids.object_q
        self.data.qpos[q : q + 3] = (x, y, 0.5 * self.spec.height)
        self.data.qpos[q + 3 : q + 7] = (math.cos(theta / 2), 0.0, 0.0, math.sin(theta / 2))
        self.data.qvel[self._ids.object_v : self._ids.object_v + 6] = 0.0

    def _set_robot_pose(self, x: float, y: float, theta: float) -> None:
        self.data.qpos[self._ids.robot_x_q] = x
        self.data.qpos[self._ids.robot_y_q] = y
        self.data.qpos[self._ids.robot_yaw_q] = theta

    def _bumper_distance(self) -> float:
        mujoco.mj_kinematics(self.model, self.data)
        return mujoco.mj_geomDistance(
            self.model, self.data, self._ids.bumper, self._ids.object, _DISTANCE_PROBE, self._fromto
        )

    def _place_robot_in_contact(self, robot_angle: float, object_angle: float, offset: float,
                                origin: np.ndarray) -> None:
        """Put the robot at O(-d, offset) and find d by bisection so the bumper gap is PLACEMENT_GAP."""
        c, s = math.cos(object_angle), math.sin(object_angle)

        def gap_at(d: float) -> float:
            self._set_robot_pose(origin[0] - d * c - offset * s, origin[1] - d * s + offset * c, robot_angle)
            return self._bumper_distance() - PLACEMENT_GAP

        lo = self.spec.half_depth  # robot centre at the face: overlapping
        hi = self.spec.half_depth + self.scenario.robot.bumper_reach + 0.5
        for _ in range(40):
            mid = 0.5 * (lo + hi)
            if gap_at(mid) > 0:
                hi = mid
            else:
                lo = mid
        gap_at(hi)

    def _read_state(self) -> PushState:
        d, ids = self.data, self._ids
        th_r = float(d.qpos[ids.robot_yaw_q])
        vx, vy = d.qvel[ids.robot_x_v], d.qvel[ids.robot_y_v]
        robot = np.array([
            d.qpos[ids.robot_x_q], d.qpos[ids.robot_y_q], wrap_angle(th_r),
            math.cos(th_r) * vx + math.sin(th_r) * vy, d.qvel[ids.robot_yaw_v],
        ])
        q, v = ids.object_q, ids.object_v
        quat = d.qpos[q + 3 : q + 7]
        th_o = math.atan2(2 * (quat[0] * quat[3] + quat[1] * quat[2]), 1 - 2 * (quat[2] ** 2 + quat[3] ** 2))
        xmat = d.xmat[ids.object_body].reshape(3, 3)
        omega_world = xmat @ d.qvel[v + 3 : v + 6]
        obj = np.array([d.qpos[q], d.qpos[q + 1], th_o, d.qvel[v], d.qvel[v + 1], omega_world[2]])

        gap = self._bumper_distance()
        bumper_point = point_in_frame(self._fromto[0:2], robot[0:2], th_r)
        angle = math.atan2(bumper_point[1], bumper_point[0])
        geometry = self.scenario.robot
        if geometry.bumper == "round":
            on_bumper = geometry.on_bumper(bumper_point)
        else:  # parallel faces have no single nearest point: the footprint must reach into the plate's strip
            lateral = point_in_frame(obj[0:2], robot[0:2], th_r)[1]
            rel = obj[2] - th_r
            half = (self.spec.radius if self.spec.kind == "cylinder"
                    else abs(math.sin(rel)) * 0.5 * self.spec.width + abs(math.cos(rel)) * 0.5 * self.spec.length)
            on_bumper = geometry.plate_overlaps(lateral - half, lateral + half)
        in_contact = gap <= CONTACT_GAP and on_bumper
        touching, robot_hit, object_hit = self._contacts()
        robot, obj = self._add_pose_noise(robot, obj)
        return PushState(
            robot=robot, object=obj, time=round(self._time, 10), in_contact=bool(in_contact),
            contact_gap=float(gap), contact_angle=float(angle), touching=touching, robot_collision=robot_hit,
            object_collision=object_hit, friction=self.friction, goal=self._goal.copy(),
        )

    def _contacts(self) -> tuple[bool, bool, bool]:
        """From MuJoCo's current contacts (within 1 mm): ``(touching, robot_hit, object_hit)``: the bumper or chassis
        touches the object; the robot, or the object, touches an obstacle."""
        ids, d = self._ids, self.data
        touching = robot_hit = object_hit = False
        for i in range(d.ncon):
            con = d.contact[i]
            if con.dist > 1e-3:
                continue
            pair = {con.geom1, con.geom2}
            if ids.object in pair and (ids.bumper in pair or ids.chassis in pair):
                touching = True
            if pair & ids.obstacles:
                object_hit |= ids.object in pair
                robot_hit |= bool(pair & {ids.bumper, ids.chassis})
        return touching, robot_hit, object_hit

    def _add_pose_noise(self, robot: np.ndarray, obj: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if self.scenario.pose_noise is not None:
            self.scenario.pose_noise.apply(self._noise_rng, robot, obj)
        return robot, obj


class _SceneIds:
    """MuJoCo indices of the named parts of a scene."""

    def __init__(self, model: mujoco.MjModel, obstacle_names: tuple[str, ...]):
        def joint(name: str) -> tuple[int, int]:
            j = model.joint(name)
            return int(j.qposadr[0]), int(j.dofadr[0])

        self.robot_x_q, self.robot_x_v = joint("robot_x")
        self.robot_y_q, self.robot_y_v = joint("robot_y")
        self.robot_yaw_q, self.robot_yaw_v = joint("robot_yaw")
        self.object_q, self.object_v = joint("object")
        self.object_body = model.body(OBJECT_BODY).id
        self.robot_body = model.body(ROBOT_BODY).id
        self.bumper = model.geom(BUMPER_GEOM).id
        self.chassis = model.geom(CHASSIS_GEOM).id
        self.object = model.geom(OBJECT_GEOM).id
        self.obstacles = {model.geom(n).id for n in obstacle_names}
        self.object_floor_pair = model.pair(OBJECT_FLOOR_PAIR).id
        self.goal_site = model.site(GOAL_SITE).id
        self.drive = model.actuator("drive").id
        self.lateral = model.actuator("lateral").id
        self.turn = model.actuator("turn").id
