"""Online filters over one rigid body's planar pose: velocities from noisy poses.

State ``[x, y, theta, vx, vy, omega]`` in W with a constant-velocity model and white-acceleration process
noise; measurements are poses ``[x, y, theta]`` whose angle residual is wrapped. :class:`PoseFilter` is the
unscented Kalman filter (filterpy) the offline preprocessing runs (:func:`mobipush.data.preprocess.ukf_velocities`);
:class:`PoseKalmanFilter` is the same filter in its linear form (three independent ``(position, velocity)``
Kalman filters, the heading's residual wrapped), equal to it to 1e-10 and ~30x faster, which the live ROS
state estimator (:mod:`mobipush.ros.estimator`) and the bag import run on 120 Hz poses. A recording
preprocessed after the fact and a state estimated live get the same velocities.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mobipush.errors import InputError


@dataclass(frozen=True)
class PoseFilterConfig:
    """Noise of the pose filter.

    Args:
        position_std: measurement noise per axis [m].
        angle_std: measurement noise of the heading [rad].
        accel_std: white linear acceleration of the process [m/s^2]; the default suits the gentle
            accelerations of pushing, raise it for faster motions.
        angular_accel_std: white angular acceleration [rad/s^2].
    """

    position_std: float = 0.002
    angle_std: float = 0.005
    accel_std: float = 0.2
    angular_accel_std: float = 0.3

    def __post_init__(self) -> None:
        for name, value in vars(self).items():
            if not (np.isfinite(value) and value > 0):
                raise InputError(f"pose filter {name}={value} must be positive")


_TWO_PI = 2.0 * math.pi


def _wrap(angle: float) -> float:
    """:func:`~mobipush.geometry.wrap_angle` for one float, bit for bit (tested), without its array dispatch: the
    filter wraps an angle about a hundred times per pose, and at 120 Hz per body that was 40% of its time."""
    wrapped = (angle + math.pi) % _TWO_PI - math.pi
    return wrapped + _TWO_PI if wrapped <= -math.pi else wrapped


def _state_residual(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    d = a - b
    d[2] = _wrap(float(d[2]))
    return d


def _state_mean(sigmas: np.ndarray, weights: np.ndarray) -> np.ndarray:
    mean = weights @ sigmas
    mean[2] = np.arctan2(weights @ np.sin(sigmas[:, 2]), weights @ np.cos(sigmas[:, 2]))
    return mean


def _pose_mean(sigmas: np.ndarray, weights: np.ndarray) -> np.ndarray:
    return _state_mean(np.column_stack([sigmas, np.zeros((len(sigmas), 3))]), weights)[:3]


def _move(x: np.ndarray, dt: float) -> np.ndarray:
    out = x.copy()
    out[0:3] += dt * x[3:6]
    out[2] = _wrap(float(out[2]))
    return out


def _measure(x: np.ndarray) -> np.ndarray:
    return x[0:3]


class PoseFilter:
    """Velocities of one body from its poses, online: :meth:`predict` over any interval, :meth:`update` with a pose.

    Example::

        f = PoseFilter(first_pose, config)
        f.predict(dt); f.update(pose)          # per measurement
        f.x                                    # (6,) [x, y, theta, vx, vy, omega]
    """

    def __init__(self, pose, config: PoseFilterConfig | None = None, nominal_dt: float = 0.1):
        from filterpy.kalman import MerweScaledSigmaPoints, UnscentedKalmanFilter

        self.config = config or PoseFilterConfig()
        c = self.config
        points = MerweScaledSigmaPoints(6, alpha=0.1, beta=2.0, kappa=-3.0, subtract=_state_residual)
        self._ukf = UnscentedKalmanFilter(dim_x=6, dim_z=3, dt=nominal_dt, fx=_move, hx=_measure, points=points,
                                          residual_x=_state_residual, residual_z=_state_residual,
                                          x_mean_fn=_state_mean, z_mean_fn=_pose_mean)
        pose = np.asarray(pose, dtype=float)
        self._ukf.x = np.array([pose[0], pose[1], _wrap(float(pose[2])), 0.0, 0.0, 0.0])
        self._ukf.P = np.diag([c.position_std**2, c.position_std**2, c.angle_std**2, 1.0, 1.0, 1.0])
        self._ukf.R = np.diag([c.position_std**2, c.position_std**2, c.angle_std**2])
        self._q_dt: float | None = None

    @property
    def x(self) -> np.ndarray:
        """``(6,)`` ``[x, y, theta, vx, vy, omega]``."""
        return self._ukf.x

    def _process_noise(self, dt: float) -> np.ndarray:
        from filterpy.common import Q_discrete_white_noise
        from scipy.linalg import block_diag

        qa = Q_discrete_white_noise(2, dt, self.config.accel_std**2)
        qw = Q_discrete_white_noise(2, dt, self.config.angular_accel_std**2)
        order = [0, 2, 4, 1, 3, 5]  # per-axis (position, velocity) blocks into [x, y, th, vx, vy, w]
        return block_diag(qa, qa, qw)[np.ix_(order, order)]

    def predict(self, dt: float) -> None:
        """Move the estimate ``dt`` seconds on (constant velocity)."""
        if dt <= 0:
            return
        if self._q_dt != dt:
            self._ukf.Q = self._process_noise(dt)
            self._q_dt = dt
        self._ukf.predict(dt=dt)

    def update(self, pose) -> None:
        """Fuse a measured pose ``(3,)``."""
        self._ukf.update(np.asarray(pose, dtype=float))

    def gated_update(self, dt: float, pose, max_sigma: float) -> bool:
        """Predict ``dt`` on and fuse ``pose`` unless it lies more than ``max_sigma`` predicted standard deviations
        away; a rejected pose leaves the filter as it was (no prediction either)."""
        saved = self._ukf.x.copy(), self._ukf.P.copy()
        self.predict(dt)
        self.update(pose)
        y, si = self._ukf.y, self._ukf.SI  # the update's innovation and its inverse covariance
        if float(np.sqrt(y @ si @ y)) > max_sigma:
            self._ukf.x, self._ukf.P = saved
            return False
        return True


class PoseKalmanFilter:
    """:class:`PoseFilter` in its linear form, with the same methods: the model is linear apart from the heading's
    wrap and its noise is separate per axis, so the filter is three two-state ``(position, velocity)`` Kalman
    filters run side by side, each with its covariance ``[[p11, p12], [p12, p22]]`` (``(3,)`` arrays, one entry per
    axis ``x, y, theta``).

    Predict over ``dt`` with white acceleration of variance ``q`` per axis:
    ``p11 += 2 dt p12 + dt^2 p22 + q dt^4/4``, ``p12 += dt p22 + q dt^3/2``, ``p22 += q dt^2``; fuse a pose with
    innovation ``y`` (heading wrapped) and ``s = p11 + r``: gains ``k1 = p11/s``, ``k2 = p12/s``. The innovation's
    Mahalanobis distance is ``sqrt(sum(y^2 / s))`` (its covariance is diagonal). It starts where the unscented
    filter stands after fusing the first pose, and agrees with it to 1e-10 from then on (tested).
    """

    def __init__(self, pose, config: PoseFilterConfig | None = None):
        self.config = config or PoseFilterConfig()
        c = self.config
        self._r = np.array([c.position_std, c.position_std, c.angle_std]) ** 2
        self._q = np.array([c.accel_std, c.accel_std, c.angular_accel_std]) ** 2
        pose = np.asarray(pose, dtype=float)
        self.position = np.array([pose[0], pose[1], _wrap(float(pose[2]))])
        self.velocity = np.zeros(3)
        self.p11, self.p12, self.p22 = self._r.copy(), np.zeros(3), np.ones(3)
        self._q_dt: float | None = None

    @property
    def x(self) -> np.ndarray:
        """``(6,)`` ``[x, y, theta, vx, vy, omega]`` (a new array)."""
        return np.concatenate([self.position, self.velocity])

    def predict(self, dt: float) -> None:
        """Move the estimate ``dt`` seconds on (constant velocity)."""
        if dt <= 0:
            return
        if self._q_dt != dt:
            q = self._q
            self._q11, self._q12, self._q22 = q * dt**4 / 4.0, q * dt**3 / 2.0, q * dt**2
            self._q_dt = dt
        self.position = self.position + dt * self.velocity
        self.position[2] = _wrap(float(self.position[2]))
        p11, p12, p22 = self.p11, self.p12, self.p22
        self.p11 = p11 + 2.0 * dt * p12 + dt * dt * p22 + self._q11
        self.p12 = p12 + dt * p22 + self._q12
        self.p22 = p22 + self._q22

    def innovation(self, pose) -> tuple[np.ndarray, np.ndarray]:
        """The residual ``(3,)`` of ``pose`` against the estimate (heading wrapped) and its variance ``(3,)``."""
        y = np.asarray(pose, dtype=float) - self.position
        y[2] = _wrap(float(y[2]))
        return y, self.p11 + self._r

    def update(self, pose) -> None:
        """Fuse a measured pose ``(3,)``."""
        self._fuse(*self.innovation(pose))

    def _fuse(self, y: np.ndarray, s: np.ndarray) -> None:
        k1, k2 = self.p11 / s, self.p12 / s
        self.position = self.position + k1 * y
        self.position[2] = _wrap(float(self.position[2]))
        self.velocity = self.velocity + k2 * y
        self.p11, self.p12, self.p22 = self.p11 - k1 * k1 * s, self.p12 - k1 * k2 * s, self.p22 - k2 * k2 * s

    def gated_update(self, dt: float, pose, max_sigma: float) -> bool:
        """Predict ``dt`` on and fuse ``pose`` unless it lies more than ``max_sigma`` predicted standard deviations
        away; a rejected pose leaves the filter as it was (no prediction either)."""
        saved = self.position, self.velocity, self.p11, self.p12, self.p22
        self.predict(dt)
        y, s = self.innovation(pose)
        if math.sqrt(float(np.sum(y * y / s))) > max_sigma:
            self.position, self.velocity, self.p11, self.p12, self.p22 = saved
            return False
        self._fuse(y, s)
        return True
