"""What a physics run did, tick by tick: the part's joint, the fingers, the contacts, the arm.

A :class:`TimelineRecorder` is sampled after every 10 ms control tick (the physics driver
calls :meth:`TimelineRecorder.sample`, 100 times per simulated second, so a sample reads
the MuJoCo data directly: no names, no per-contact objects) and takes named moments
(:meth:`TimelineRecorder.mark`: the time and a copy of the full state, so a picture can be
re-rendered there). :meth:`TimelineRecorder.timeline` freezes what was recorded into a
:class:`PhysicsTimeline`.

What "on the part" means: a finger geom in contact (a positive normal force) with the
target part's body or any body the target part carries (a knob or handle mounted on a
drawer moves with it, fixed or not). The hand and the object: any arm or finger geom
against any body of the object (its static frame included).
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from yoeo_robot.errors import InputError

if TYPE_CHECKING:
    from yoeo_robot.sim.physics.world import PhysicsWorld

__all__ = ["PhysicsMark", "PhysicsTimeline", "TimelineRecorder"]

END_MARK = "end"
"""The name of the moment :meth:`TimelineRecorder.timeline` adds when none was marked so."""


class PhysicsMark(NamedTuple):
    """A named moment: its name, simulated time [s] and the world's state there
    (``{"qpos", "qvel", "act"}``: copies of MuJoCo's arrays)."""

    name: str
    t_s: float
    state: dict[str, np.ndarray]


@dataclass(frozen=True, eq=False)
class PhysicsTimeline:
    """The per-tick record of one physics run (see the module docstring).

    Attributes:
        part_index: the object part followed (None: none).
        joint_type: its joint, ``prismatic``, ``revolute`` or ``fixed``.
        t_s: simulated time of each sample [s] (T,).
        part_joint: the part's joint coordinate [m or rad] (T,); 0 for a fixed part or none.
        finger_force_n: sum of the fingers' normal forces on anything [N] (T,).
        finger_on_part: a finger touches the part or a body it carries (T,) bool.
        hand_on_object_n: largest normal force between an arm or finger geom and any
            object body [N] (T,).
        arm_torque_ratio: largest |actuator torque| / torque limit over the arm's joints (T,).
        marks: the named moments, in the order taken.
    """

    part_index: int | None
    joint_type: str
    t_s: np.ndarray
    part_joint: np.ndarray
    finger_force_n: np.ndarray
    finger_on_part: np.ndarray
    hand_on_object_n: np.ndarray
    arm_torque_ratio: np.ndarray
    marks: list[PhysicsMark] = field(default_factory=list)

    def __len__(self) -> int:
        return len(self.t_s)

    @property
    def joint_unit(self) -> str:
        """``rad`` for a revolute part, else ``m``."""
        return "rad" if self.joint_type == "revolute" else "m"

    def mark(self, name: str) -> PhysicsMark:
        """The (last) moment called ``name``; :class:`InputError` naming those there are."""
        for mark in reversed(self.marks):
            if mark.name == name:
                return mark
        have = ", ".join(repr(m.name) for m in self.marks) or "none"
        raise InputError(f"the timeline has no moment {name!r} (marked: {have})", key="moment")

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON values: the arrays as lists rounded to 0.1 ms, 1 um or 1 urad, 1 mN
        and 1e-4 of a torque limit; the marks with their states (9 decimals)."""
        return {
            "part_index": self.part_index,
            "joint_type": self.joint_type,
            "joint_unit": self.joint_unit,
            "t_s": np.round(self.t_s, 4).tolist(),
            "part_joint": np.round(self.part_joint, 6).tolist(),
            "finger_force_n": np.round(self.finger_force_n, 3).tolist(),
            "finger_on_part": [bool(v) for v in self.finger_on_part],
            "hand_on_object_n": np.round(self.hand_on_object_n, 3).tolist(),
            "arm_torque_ratio": np.round(self.arm_torque_ratio, 4).tolist(),
            "marks": [
                {
                    "name": m.name,
                    "t_s": round(m.t_s, 4),
                    **{key: np.round(value, 9).tolist() for key, value in m.state.items()},
                }
                for m in self.marks
            ],
        }

    def summary(self) -> dict[str, Any]:
        """Peaks and end values (plain JSON values; None where nothing was sampled)."""
        n = len(self)
        on = np.asarray(self.finger_on_part, dtype=bool)
        start = float(self.part_joint[0]) if n else None
        out: dict[str, Any] = {
            "part_index": self.part_index,
            "joint_type": self.joint_type,
            "joint_unit": self.joint_unit,
            "ticks": n,
            "duration_s": round(float(self.t_s[-1] - self.t_s[0]), 4) if n else None,
            "joint_start": None if start is None else round(start, 6),
            "joint_end": round(float(self.part_joint[-1]), 6) if n else None,
            "joint_travel": round(float(self.part_joint[-1]) - start, 6) if n else None,
            "joint_peak_travel": (
                round(float(np.max(np.abs(self.part_joint - start))), 6) if n else None
            ),
            "peak_finger_force_n": round(float(self.finger_force_n.max()), 3) if n else None,
            "peak_hand_on_object_n": round(float(self.hand_on_object_n.max()), 3) if n else None,
            "peak_arm_torque_ratio": round(float(self.arm_torque_ratio.max()), 4) if n else None,
            "finger_on_part_share": round(float(on.mean()), 4) if n else None,
            "first_finger_on_part_s": (
                round(float(self.t_s[np.argmax(on)]), 4) if n and on.any() else None
            ),
            "marks": {m.name: round(m.t_s, 4) for m in self.marks},
        }
        return out

    def write_csv(self, path: str | Path) -> Path:
        """The per-tick arrays as CSV (one row per sample, units in the header)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        header = [
            "t_s",
            f"part_joint_{self.joint_unit}",
            "finger_force_n",
            "finger_on_part",
            "hand_on_object_n",
            "arm_torque_ratio",
        ]
        with path.open("w", newline="", encoding="utf-8") as f:
            writer = csv.writer(f)
            writer.writerow(header)
            for row in zip(
                self.t_s,
                self.part_joint,
                self.finger_force_n,
                self.finger_on_part,
                self.hand_on_object_n,
                self.arm_torque_ratio,
                strict=True,
            ):
                t, q, ff, on, ho, tr = row
                writer.writerow(
                    [f"{t:.4f}", f"{q:.6f}", f"{ff:.3f}", int(bool(on)), f"{ho:.3f}", f"{tr:.4f}"]
                )
        return path


class TimelineRecorder:
    """Records a :class:`PhysicsTimeline` of ``world`` following object part
    ``part_index`` (None: no part; its joint reads 0 and no finger is ever on it).

    Everything that needs names is looked up here once; :meth:`sample` reads arrays.
    """

    def __init__(self, world: PhysicsWorld, part_index: int | None) -> None:
        import mujoco

        self._mj = mujoco
        self.world = world
        m = world.model
        layout = world.layout
        self._wrench = np.zeros(6)

        def body_id(name: str) -> int:
            return mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name)

        from yoeo_robot.sim.physics.render import arm_geom_ids

        hand = np.zeros(m.ngeom, dtype=bool)
        hand[arm_geom_ids(world)] = True
        finger_body = np.array(
            [
                (mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b) or "").startswith("finger_")
                for b in range(m.nbody)
            ]
        )
        self._hand = hand
        self._finger = finger_body[m.geom_bodyid]

        object_root = body_id("object") if layout.object_parts else -1
        object_body = m.body_rootid == object_root if object_root >= 0 else np.zeros(m.nbody, bool)
        self._object = object_body[m.geom_bodyid]

        self.part_index = None if part_index is None else int(part_index)
        carried = np.zeros(m.nbody, dtype=bool)
        self._joint_qadr: int | None = None
        self.joint_type = "fixed"
        if self.part_index is not None:
            if not 0 <= self.part_index < len(layout.object_parts):
                raise InputError(
                    f"part {self.part_index} out of range "
                    f"[0, {len(layout.object_parts) - 1}] of the world's object",
                    key="part_index",
                )
            target = body_id(layout.object_parts[self.part_index])
            for b in range(m.nbody):  # parents come before children in MuJoCo's order
                carried[b] = b == target or (b > 0 and carried[m.body_parentid[b]])
            joint_name = layout.object_joints[self.part_index]
            if joint_name is not None:
                jid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, joint_name)
                self._joint_qadr = int(m.jnt_qposadr[jid])
                hinge = int(m.jnt_type[jid]) == int(mujoco.mjtJoint.mjJNT_HINGE)
                self.joint_type = "revolute" if hinge else "prismatic"
        self._on_part = carried[m.geom_bodyid]

        arm_joints = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in layout.arm_joints]
        self._arm_dof = np.array([m.jnt_dofadr[j] for j in arm_joints])
        self._inverse_limit = 1.0 / np.asarray(world.torque_limit, dtype=float)
        self._rows: list[tuple[float, float, float, bool, float, float]] = []
        self._marks: list[PhysicsMark] = []

    def sample(self) -> None:
        """Record the world now (after a control tick): a few microseconds plus one force
        read per contact that involves the hand."""
        m, d = self.world.model, self.world.data
        joint = 0.0 if self._joint_qadr is None else float(d.qpos[self._joint_qadr])
        finger_force = 0.0
        hand_on_object = 0.0
        on_part = False
        if d.ncon:
            geoms = d.contact.geom
            g1, g2 = geoms[:, 0], geoms[:, 1]
            hand1, hand2 = self._hand[g1], self._hand[g2]
            for i in np.flatnonzero(hand1 | hand2):
                self._mj.mj_contactForce(m, d, int(i), self._wrench)
                force = float(self._wrench[0])
                other = g2[i] if hand1[i] else g1[i]
                if self._object[other]:
                    hand_on_object = max(hand_on_object, force)
                if self._finger[g1[i]] or self._finger[g2[i]]:
                    finger_force += force
                    if force > 0.0 and self._on_part[other]:
                        on_part = True
        torque = float(np.max(np.abs(d.qfrc_actuator[self._arm_dof]) * self._inverse_limit))
        self._rows.append((float(d.time), joint, finger_force, on_part, hand_on_object, torque))

    def mark(self, name: str) -> None:
        """Record the moment ``name``: the simulated time and a copy of ``qpos``, ``qvel``
        and ``act``."""
        d = self.world.data
        state = {"qpos": d.qpos.copy(), "qvel": d.qvel.copy(), "act": d.act.copy()}
        self._marks.append(PhysicsMark(str(name), float(d.time), state))

    def timeline(self) -> PhysicsTimeline:
        """What was recorded so far. Without a moment called ``end``, the world's state
        now is added as one (so a picture of the run's end needs no extra call)."""
        rows = np.array(self._rows, dtype=float).reshape(-1, 6)
        marks = list(self._marks)
        if not any(m.name == END_MARK for m in marks):
            d = self.world.data
            state = {"qpos": d.qpos.copy(), "qvel": d.qvel.copy(), "act": d.act.copy()}
            marks.append(PhysicsMark(END_MARK, float(d.time), state))
        return PhysicsTimeline(
            part_index=self.part_index,
            joint_type=self.joint_type,
            t_s=rows[:, 0].copy(),
            part_joint=rows[:, 1].copy(),
            finger_force_n=rows[:, 2].copy(),
            finger_on_part=rows[:, 3].astype(bool),
            hand_on_object_n=rows[:, 4].copy(),
            arm_torque_ratio=rows[:, 5].copy(),
            marks=marks,
        )
