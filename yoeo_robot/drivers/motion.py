"""Small joint-space motions the driver plans itself (homing, benchmarks, CLI jogs).

A synchronised quintic (minimum-jerk) move from rest to rest: every joint starts and stops
together, with zero velocity and acceleration at both ends. Its peaks are
``15/8 * d / T`` for the speed and ``10 / sqrt(3) * d / T^2`` for the acceleration, so the
duration follows directly from the caps.
"""

from __future__ import annotations

import numpy as np

from yoeo_robot.geometry import wrap_to_pi
from yoeo_robot.trajectory import CONTROL_RATE_HZ, JointTrajectory, quintic_profile

__all__ = ["nearest_equivalent", "plan_joint_move"]

_SPEED_PEAK = 15.0 / 8.0
_ACCEL_PEAK = 10.0 / np.sqrt(3.0)


def nearest_equivalent(q_from: np.ndarray, q_to: np.ndarray, continuous: np.ndarray) -> np.ndarray:
    """``q_to`` with each continuous joint moved by whole turns to the branch nearest ``q_from``.

    Args:
        q_from, q_to: joint positions (n,) [rad].
        continuous: mask of continuous joints (n,).
    """
    q_to = np.array(q_to, dtype=float, copy=True)
    delta = q_to - q_from
    wrapped = wrap_to_pi(delta)
    q_to[continuous] = (q_from + wrapped)[continuous]
    return q_to


def plan_joint_move(
    q_from: np.ndarray,
    q_to: np.ndarray,
    *,
    max_speed: np.ndarray,
    max_accel: np.ndarray,
    scale: float = 0.8,
    dt: float = 1.0 / CONTROL_RATE_HZ,
    min_duration_s: float = 0.1,
) -> JointTrajectory:
    """A rest-to-rest quintic from ``q_from`` to ``q_to`` within ``scale`` times the caps.

    Args:
        q_from, q_to: start and goal (n,) [rad].
        max_speed: speed caps (n,) [rad/s].
        max_accel: acceleration caps (n,) [rad/s^2].
        scale: fraction of the caps to use (0, 1].
        dt: sample period [s].
        min_duration_s: shortest move [s].

    Returns:
        A :class:`JointTrajectory` whose last sample is exactly ``q_to``.
    """
    q_from = np.asarray(q_from, float)
    q_to = np.asarray(q_to, float)
    if not 0.0 < scale <= 1.0:
        raise ValueError(f"scale must be in (0, 1], got {scale}")
    d = np.abs(q_to - q_from)
    t_speed = _SPEED_PEAK * d / (scale * np.asarray(max_speed, float))
    t_accel = np.sqrt(_ACCEL_PEAK * d / (scale * np.asarray(max_accel, float)))
    duration = float(max(min_duration_s, np.max(t_speed), np.max(t_accel)))
    # a whole number of samples, rounded up so the peaks stay under the caps
    steps = int(np.ceil(duration / dt - 1e-9))
    duration = steps * dt
    t = np.arange(steps + 1) * dt
    pos, vel, acc = quintic_profile(t, duration)
    delta = q_to - q_from
    q = q_from + pos[:, None] * delta
    q[-1] = q_to
    return JointTrajectory(t=t, q=q, qd=vel[:, None] * delta, qdd=acc[:, None] * delta, dt=dt)
