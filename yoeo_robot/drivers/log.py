"""The record of one ``execute`` call: one row per control cycle, with its file formats.

Kept apart from the driver interface so that errors, the safety layer and the run record can
name it without importing the driver (:mod:`yoeo_robot.drivers.base`).
"""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["PHASE_NAMES", "PHASE_SETTLE", "PHASE_STOP", "PHASE_TRACK", "ExecutionLog", "LogBuilder"]

PHASE_TRACK, PHASE_SETTLE, PHASE_STOP = 0, 1, 2
PHASE_NAMES = ("track", "settle", "stop")


@dataclass(frozen=True)
class ExecutionLog:
    """What happened during one ``execute`` call, one row per control cycle.

    Attributes:
        t: cycle time from the start [s] (K,).
        sample: trajectory sample index tracked in that cycle (K,).
        phase: 0 track, 1 settle (holding the last sample), 2 stop (K,).
        q_planned, qd_planned: the plan at that cycle (K, n) [rad, rad/s].
        qd_requested: planned qd + kp * (planned q - measured q), before clipping (K, n).
        qd_commanded: what the backend actually sent after clipping (K, n) [rad/s].
        q_measured, qd_measured: the arm's feedback at the start of the cycle (K, n).
        clipped: per joint, whether a safety rule changed the request (K, n).
        lateness_s: how late the cycle started against its deadline (K,) [s].
        period_s: control period [s].
        status: ``completed``, ``stopped`` (stop() was called), ``fault``,
            ``interrupted`` or ``error``.
        message: one line about the outcome.
        backend: driver type.
        stop_check: after a motion that ended early, what the readings after the stop found
            (``at_rest``, ``max_speed_deg_s``, ``after_s`` ...; those readings are the last
            ``stop`` rows); None when the motion completed.
    """

    t: np.ndarray
    sample: np.ndarray
    phase: np.ndarray
    q_planned: np.ndarray
    qd_planned: np.ndarray
    qd_requested: np.ndarray
    qd_commanded: np.ndarray
    q_measured: np.ndarray
    qd_measured: np.ndarray
    clipped: np.ndarray
    lateness_s: np.ndarray
    period_s: float
    status: str
    message: str
    backend: str
    stop_check: dict[str, Any] | None = None
    compliance: dict[str, Any] | None = None
    guard: dict[str, Any] | None = None

    def __len__(self) -> int:
        return len(self.t)

    @property
    def tracking_error_rad(self) -> np.ndarray:
        """|planned q - measured q| per cycle (K, n) [rad]."""
        return np.abs(self.q_planned - self.q_measured)

    def error_at_end_of_plan_rad(self) -> np.ndarray | None:
        """|error| per joint at the last tracking cycle (n,) [rad], None if never tracked."""
        rows = np.flatnonzero(self.phase == PHASE_TRACK)
        if len(rows) == 0:
            return None
        return self.tracking_error_rad[rows[-1]]

    def final_error_rad(self) -> np.ndarray | None:
        """|error| per joint at the last measurement, after settling (n,) [rad]."""
        if len(self) == 0:
            return None
        return self.tracking_error_rad[-1]

    def summary(self) -> dict[str, Any]:
        """Headline figures (degrees and milliseconds for people)."""
        end = self.error_at_end_of_plan_rad()
        final = self.final_error_rad()
        late_ms = self.lateness_s * 1000.0
        return {
            "status": self.status,
            "message": self.message,
            "backend": self.backend,
            "cycles": len(self),
            "duration_s": float(self.t[-1]) if len(self) else 0.0,
            "period_ms": self.period_s * 1000.0,
            "max_tracking_error_deg": float(np.rad2deg(self.tracking_error_rad.max()))
            if len(self)
            else 0.0,
            "error_at_end_of_plan_deg": None if end is None else np.rad2deg(end).tolist(),
            "final_error_deg": None if final is None else np.rad2deg(final).tolist(),
            "clipped_cycles": int(self.clipped.any(axis=1).sum()) if len(self) else 0,
            "lateness_ms_p50": float(np.percentile(late_ms, 50)) if len(self) else 0.0,
            "lateness_ms_p99": float(np.percentile(late_ms, 99)) if len(self) else 0.0,
            "stop_check": self.stop_check,
            "compliance": self.compliance,
            "guard": self.guard,
        }

    def save_npz(self, path: str | Path) -> None:
        """Write every array and the outcome to ``path`` (.npz)."""
        np.savez_compressed(
            path,
            **{k: getattr(self, k) for k in _LOG_ARRAYS},
            period_s=np.float64(self.period_s),
            status=np.array(self.status),
            message=np.array(self.message),
            backend=np.array(self.backend),
            **{
                k: np.array("" if getattr(self, k) is None else json.dumps(getattr(self, k)))
                for k in _LOG_RECORDS
            },
        )

    @classmethod
    def load_npz(cls, path: str | Path) -> ExecutionLog:
        with np.load(path, allow_pickle=False) as data:
            records = {k: str(data[k]) if k in data.files else "" for k in _LOG_RECORDS}
            return cls(
                **{k: data[k] for k in _LOG_ARRAYS},
                period_s=float(data["period_s"]),
                status=str(data["status"]),
                message=str(data["message"]),
                backend=str(data["backend"]),
                **{k: json.loads(text) if text else None for k, text in records.items()},
            )

    def to_csv(self, path: str | Path) -> None:
        """One row per cycle; joint columns in radians."""
        n = self.q_planned.shape[1] if self.q_planned.ndim == 2 else 0
        cols = ["t_s", "sample", "phase", "lateness_s"]
        groups = (
            "q_planned",
            "qd_planned",
            "qd_requested",
            "qd_commanded",
            "q_measured",
            "qd_measured",
            "clipped",
        )
        for g in groups:
            cols += [f"{g}_{j + 1}" for j in range(n)]
        with open(path, "w", newline="") as fh:
            writer = csv.writer(fh)
            writer.writerow(cols)
            for k in range(len(self)):
                row: list[Any] = [
                    f"{self.t[k]:.6f}",
                    int(self.sample[k]),
                    PHASE_NAMES[int(self.phase[k])],
                    f"{self.lateness_s[k]:.6f}",
                ]
                for g in groups:
                    values = getattr(self, g)[k]
                    row += [int(v) if g == "clipped" else f"{v:.7g}" for v in values]
                writer.writerow(row)


_LOG_ARRAYS = (
    "t",
    "sample",
    "phase",
    "q_planned",
    "qd_planned",
    "qd_requested",
    "qd_commanded",
    "q_measured",
    "qd_measured",
    "clipped",
    "lateness_s",
)
_LOG_RECORDS = ("stop_check", "compliance", "guard")  # dicts, stored as JSON text (or "")


class LogBuilder:
    """Collects one row per control cycle; ``build`` makes the :class:`ExecutionLog`."""

    def __init__(self, n: int, period_s: float, backend: str) -> None:
        self.n = n
        self.period_s = period_s
        self.backend = backend
        self.rows: dict[str, list[Any]] = {k: [] for k in _LOG_ARRAYS}
        # a dict, or an object with summary() (an Admittance, a ContactGuard), for the log
        self.compliance: Any = None
        self.guard: Any = None

    def add(self, **values: Any) -> None:
        for k in _LOG_ARRAYS:
            self.rows[k].append(values[k])

    def __len__(self) -> int:
        return len(self.rows["t"])

    def build(
        self, status: str, message: str, *, stop_check: dict[str, Any] | None = None
    ) -> ExecutionLog:
        n = self.n
        shapes = {
            "t": (0,),
            "sample": (0,),
            "phase": (0,),
            "lateness_s": (0,),
            "clipped": (0, n),
        }
        arrays: dict[str, np.ndarray] = {}
        for k in _LOG_ARRAYS:
            dtype = {"sample": np.int64, "phase": np.int8, "clipped": bool}.get(k, float)
            if self.rows[k]:
                arrays[k] = np.array(self.rows[k], dtype=dtype)
            else:
                arrays[k] = np.zeros(shapes.get(k, (0, n)), dtype=dtype)
        return ExecutionLog(
            **arrays,
            period_s=self.period_s,
            status=status,
            message=message,
            backend=self.backend,
            stop_check=stop_check,
            compliance=_summary(self.compliance),
            guard=_summary(self.guard),
        )


def _summary(what: Any) -> dict[str, Any] | None:
    if what is None or isinstance(what, dict):
        return what
    return {"active": True, **what.summary()}
