"""The joint trajectory that planning produces and every driver executes."""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

__all__ = ["CONTROL_RATE_HZ", "JointTrajectory", "fade_offset", "quintic_profile", "shift_offset"]

CONTROL_RATE_HZ = 100.0  # Kinova Gen2 control loop: velocity points are streamed at 100 Hz


@dataclass(frozen=True)
class JointTrajectory:
    """A time-sampled joint trajectory.

    Attributes:
        t: sample times from the start (T,) [s], uniformly spaced by ``dt``.
        q: joint positions (T, n) [rad], in Kinova API angles converted to radians.
        qd: joint velocities (T, n) [rad/s].
        qdd: joint accelerations (T, n) [rad/s^2].
        dt: sample period [s] (1 / 100 Hz for the drivers).
        phase: optional per-sample phase label index into ``phase_names`` (T,), e.g.
            approach / contact / retreat; contact phases allow finger contact.
        phase_names: names of the phases.
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    dt: float = 1.0 / CONTROL_RATE_HZ
    phase: np.ndarray | None = None
    phase_names: tuple[str, ...] = field(default_factory=tuple)

    def __post_init__(self) -> None:
        n = len(self.t)
        for name in ("q", "qd", "qdd"):
            arr = getattr(self, name)
            if arr.ndim != 2 or arr.shape[0] != n:
                raise ValueError(f"{name} must be (T, n) with T={n}, got {arr.shape}")
        if self.phase is not None and len(self.phase) != n:
            raise ValueError(f"phase must have {n} entries, got {len(self.phase)}")

    @property
    def duration_s(self) -> float:
        return float(self.t[-1] - self.t[0]) if len(self.t) else 0.0

    @property
    def n_joints(self) -> int:
        return int(self.q.shape[1])

    def __len__(self) -> int:
        return len(self.t)

    def save_npz(self, path) -> None:
        np.savez_compressed(
            path,
            t=self.t,
            q=self.q,
            qd=self.qd,
            qdd=self.qdd,
            dt=np.float64(self.dt),
            phase=self.phase if self.phase is not None else np.zeros(0, dtype=np.int16),
            phase_names=np.array(self.phase_names, dtype=str),
        )

    @classmethod
    def load_npz(cls, path) -> JointTrajectory:
        with np.load(path, allow_pickle=False) as data:
            phase = data["phase"] if data["phase"].size else None
            return cls(
                t=data["t"],
                q=data["q"],
                qd=data["qd"],
                qdd=data["qdd"],
                dt=float(data["dt"]),
                phase=phase,
                phase_names=tuple(str(s) for s in data["phase_names"]),
            )


def quintic_profile(t: np.ndarray, duration_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The rest-to-rest minimum-jerk blend from 0 to 1 over ``duration_s`` at times ``t``
    [s]: its value, rate [1/s] and acceleration [1/s^2] (zero rate and acceleration at
    both ends)."""
    s = t / duration_s
    pos = 10 * s**3 - 15 * s**4 + 6 * s**5
    vel = (30 * s**2 - 60 * s**3 + 30 * s**4) / duration_s
    acc = (60 * s - 180 * s**2 + 120 * s**3) / duration_s**2
    return pos, vel, acc


def fade_offset(trajectory: JointTrajectory, offset_rad: np.ndarray) -> JointTrajectory:
    """``trajectory`` started ``offset_rad`` (n,) away from its first sample and blended back
    onto its own path by its end (a quintic smoothstep: the offset's velocity and
    acceleration are zero at both ends). What follows a compliant motion that left the arm
    off the planned path: the next move starts where the arm is and ends where it was
    planned to."""
    offset = np.asarray(offset_rad, float).reshape(1, -1)
    T = trajectory.duration_s
    if T <= 0.0:
        return trajectory
    pos, vel, acc = quintic_profile(trajectory.t - trajectory.t[0], T)
    return replace(
        trajectory,
        q=trajectory.q + (1.0 - pos)[:, None] * offset,
        qd=trajectory.qd - vel[:, None] * offset,
        qdd=trajectory.qdd - acc[:, None] * offset,
    )


def shift_offset(trajectory: JointTrajectory, offset_rad: np.ndarray) -> JointTrajectory:
    """``trajectory`` moved by ``offset_rad`` (n,) at every sample: a held part's motion
    after the grasp ended off its plan (the hand holds the part where it is)."""
    return replace(trajectory, q=trajectory.q + np.asarray(offset_rad, float).reshape(1, -1))
