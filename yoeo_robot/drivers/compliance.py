"""Admittance on a constrained motion: the tool yields to forces across its path.

A drawer's rail or a lid's hinge fixes the path the held part can take; the plan's path is
the estimated one, a few degrees or millimetres off. A stiff position-controlled arm then
pushes against the mechanism with a force that grows with the distance travelled, until a
joint reaches its torque limit (a pull that the safety layer stops as "blocked"). With
:class:`Admittance` the driver estimates the wrench the world exerts on the tool from the
arm's gravity-free joint torques (Kinova's ``GetAngularForceGravityFree``; the physics world's
actuator torque minus its gravity and bias forces) and moves the tool along the part of the
force that lies across the planned path:

    v_offset = gain * (|F_across| - deadband)+ * F_across / |F_across|

The force along the path is not yielded to, so a locked drawer still trips the torque limit
(exit 5). The offset is bounded (``max_offset_mm``, its speed by ``max_speed_mm_s``), the tool's
orientation is kept, and the joint velocities it adds pass the same safety layer as the plan's
(speed, step, joint and workspace limits). The wrench is ``F = -(J^T)^+ tau_gf`` with the tool
Jacobian ``J`` (base axes, tool point) of the driver's forward kinematics, by central
differences, and a damped pseudo-inverse near singular poses.

A :class:`ContactGuard` watches the reach onto a grasp the same way: the hand's fingertips
stand a few centimetres beyond the tool point, and where they meet the surface behind a
handle before the tool gets to the grasp, pushing on to the plan's end strains the arm
into its torque limit. The guard stops the reach once the force on the tool has grown by
``force_n`` over its value at the reach's start: within ``max_short_mm`` of the plan's end
that is the grasp (the hand closes there), further out it is a strike (exit 5, reason
``contact``).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

__all__ = ["Admittance", "ContactGuard", "numeric_tool_jacobian", "wrench_from_torque"]

FkFn = Callable[[np.ndarray], np.ndarray]

_FD_STEP_RAD = 1e-6
_DAMPING = 1e-3  # damped least squares near singular poses [m or rad]
_MIN_PLAN_SPEED_MPS = 1e-3  # below this the planned direction is kept from before


_TWIST_CHORD_M = 0.005  # a held motion whose tool point travels less than this is a twist


def _path_length(fk: FkFn, trajectory: Any, samples: int = 12) -> float:
    """Length of the tool point's planned path [m], from ``samples`` points along it."""
    q = np.asarray(trajectory.q, float)
    index = np.unique(np.linspace(0, len(q) - 1, samples).round().astype(int))
    points = np.array([np.asarray(fk(q[i]), float)[:3, 3] for i in index])
    return float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum())


def numeric_tool_jacobian(fk: FkFn, q: np.ndarray) -> np.ndarray:
    """Tool Jacobian (6, n) in base axes at the tool point (linear [m/rad]; angular
    [rad/rad]) of ``fk`` at ``q``, by central differences."""
    q = np.asarray(q, float)
    n = len(q)
    J = np.zeros((6, n))
    for i in range(n):
        dq = np.zeros(n)
        dq[i] = _FD_STEP_RAD
        Tp = np.asarray(fk(q + dq), float)
        Tm = np.asarray(fk(q - dq), float)
        J[:3, i] = (Tp[:3, 3] - Tm[:3, 3]) / (2 * _FD_STEP_RAD)
        W = Tp[:3, :3] @ Tm[:3, :3].T  # the small rotation from minus to plus, base axes
        J[3:, i] = np.array([W[2, 1] - W[1, 2], W[0, 2] - W[2, 0], W[1, 0] - W[0, 1]]) / (
            4 * _FD_STEP_RAD
        )
    return J


def wrench_from_torque(J: np.ndarray, torque_gravity_free: np.ndarray) -> np.ndarray:
    """The wrench (force [N]; moment [N m], base axes, at the tool point) the world exerts on
    the tool, from the gravity-free joint torques the actuators apply at rest
    (``tau = -J^T F``), by damped least squares."""
    tau = np.asarray(torque_gravity_free, float)
    JJt = J @ J.T + _DAMPING**2 * np.eye(6)
    return -np.linalg.solve(JJt, J @ tau)


class Admittance:
    """The tool's offset from a planned motion, grown from the force across the path.

    Args:
        config: :class:`~yoeo_robot.drivers.config.ComplianceConfig`.
        fk: the driver's forward kinematics.
        trajectory: the planned motion (its chord is the direction before the plan moves).
        period_s: control period [s].
    """

    def __init__(self, config: Any, fk: FkFn, trajectory: Any, period_s: float) -> None:
        self.gain = float(config.gain_mm_s_per_n) * 1e-3
        self.deadband = float(config.deadband_n)
        self.max_offset = float(config.max_offset_mm) * 1e-3
        self.max_speed = float(config.max_speed_mm_s) * 1e-3
        self.fk = fk
        self.period_s = float(period_s)
        n = trajectory.q.shape[1]
        self.dq = np.zeros(n)
        """Joint offset added to the plan [rad]."""
        self.offset = np.zeros(3)
        """The tool's offset from the planned path [m], base frame."""
        chord = (
            np.asarray(fk(trajectory.q[-1]), float)[:3, 3]
            - np.asarray(fk(trajectory.q[0]), float)[:3, 3]
        )
        norm = float(np.linalg.norm(chord))
        self.twist = norm < _TWIST_CHORD_M and _path_length(fk, trajectory) < _TWIST_CHORD_M
        """The tool point hardly travels (a knob's twist): no direction along the path, the
        tool yields to force in every direction."""
        self.direction = chord / norm if norm > 1e-6 and not self.twist else None
        self.peak_force_n = 0.0
        self.peak_across_n = 0.0
        self.cycles_yielding = 0
        self.limited = False

    def update(
        self, q: np.ndarray, qd_plan: np.ndarray, torque_gravity_free: np.ndarray
    ) -> np.ndarray:
        """One control cycle at the measured ``q``: returns the joint velocity to add to the
        plan's [rad/s] (and adds its integral to :attr:`dq`)."""
        J = numeric_tool_jacobian(self.fk, q)
        force = wrench_from_torque(J, torque_gravity_free)[:3]
        v_plan = J[:3] @ np.asarray(qd_plan, float)
        speed = float(np.linalg.norm(v_plan))
        if speed > _MIN_PLAN_SPEED_MPS and not self.twist:
            self.direction = v_plan / speed
        across = (
            force if self.direction is None else force - (force @ self.direction) * self.direction
        )
        magnitude = float(np.linalg.norm(across))
        self.peak_force_n = max(self.peak_force_n, float(np.linalg.norm(force)))
        self.peak_across_n = max(self.peak_across_n, magnitude)
        if magnitude <= self.deadband:
            return np.zeros_like(self.dq)
        v = self.gain * (magnitude - self.deadband) * across / magnitude
        v_norm = float(np.linalg.norm(v))
        if v_norm > self.max_speed:
            v *= self.max_speed / v_norm
        step = v * self.period_s
        reach = float(np.linalg.norm(self.offset + step))
        if reach > self.max_offset:
            # at the bound: only the part of the step that does not lead further out
            outward = self.offset / max(float(np.linalg.norm(self.offset)), 1e-12)
            step = step - max(float(step @ outward), 0.0) * outward
            self.limited = True
            if float(np.linalg.norm(self.offset + step)) > self.max_offset:
                return np.zeros_like(self.dq)
        twist = np.concatenate([step / self.period_s, np.zeros(3)])
        JJt = J @ J.T + _DAMPING**2 * np.eye(6)
        rate = J.T @ np.linalg.solve(JJt, twist)
        self.offset += step
        self.dq += rate * self.period_s
        self.cycles_yielding += 1
        return rate

    def summary(self) -> dict[str, Any]:
        """What the admittance did (for the execution log)."""
        return {
            "offset_mm": np.round(self.offset * 1000.0, 2).tolist(),
            "offset_norm_mm": round(float(np.linalg.norm(self.offset)) * 1000.0, 2),
            "joint_offset_rad": np.round(self.dq, 6).tolist(),
            "peak_force_n": round(self.peak_force_n, 2),
            "peak_across_n": round(self.peak_across_n, 2),
            "cycles_yielding": int(self.cycles_yielding),
            "at_offset_bound": bool(self.limited),
        }


class ContactGuard:
    """Stops a reach at contact: the tool force's growth over the reach's start.

    Args:
        config: :class:`~yoeo_robot.drivers.config.ContactGuardConfig`.
        fk: the driver's forward kinematics.
        trajectory: the planned reach.
    """

    def __init__(self, config: Any, fk: FkFn, trajectory: Any) -> None:
        self.force_n = float(config.force_n)
        self.max_short = float(config.max_short_mm) * 1e-3
        self.baseline_cycles = int(config.baseline_cycles)
        self.fk = fk
        self.end = np.asarray(fk(trajectory.q[-1]), float)[:3, 3]
        self._samples: list[np.ndarray] = []
        self.baseline: np.ndarray | None = None
        self.peak_n = 0.0
        self.hit: dict[str, Any] | None = None

    def update(self, q: np.ndarray, torque_gravity_free: np.ndarray) -> bool:
        """One control cycle at the measured ``q``: True once the contact is met (then
        :attr:`hit` says where)."""
        J = numeric_tool_jacobian(self.fk, q)
        force = wrench_from_torque(J, torque_gravity_free)[:3]
        if self.baseline is None:
            self._samples.append(force)
            if len(self._samples) >= self.baseline_cycles:
                self.baseline = np.mean(self._samples, axis=0)
            return False
        grown = float(np.linalg.norm(force - self.baseline))
        self.peak_n = max(self.peak_n, grown)
        if grown < self.force_n:
            return False
        short = float(np.linalg.norm(self.end - np.asarray(self.fk(q), float)[:3, 3]))
        self.hit = {
            "force_n": round(grown, 2),
            "short_mm": round(short * 1000.0, 1),
            "at_grasp": short <= self.max_short,
        }
        return True

    def summary(self) -> dict[str, Any]:
        """What the guard saw (for the execution log)."""
        return {
            "triggered": self.hit is not None,
            "peak_n": round(self.peak_n, 2),
            **(self.hit or {}),
        }
