"""The physical world at run time: step it, command the arm and fingers, read its state.

:class:`PhysicsWorld` wraps one MuJoCo model and its data. Commands follow the real arm:
joint velocity set-points [rad/s] (clipped to Kinova's speed limits, held until the next
command, as the firmware holds the last 100 Hz stream point) and finger open/close
set-points. Time advances in control ticks (10 ms); on each tick the servos' integrated
set-points are kept within ``ArmPhysics.max_lag_rad`` of the measured angles and the
self-locking fingers' opening limits follow them.

Readings: arm joint angles [rad, Kinova API angles], velocities [rad/s] and actuator
torques [N m] (the total actuator torque on each joint, gravity compensation included,
never above the torque limit: what the SDK's angular-force call reports), finger angles,
each object part's joint coordinate [m or rad], the tool pose and Jacobian, and contacts.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from yoeo_robot.sim.physics.config import PhysicsConfig
from yoeo_robot.sim.physics.mjcf import TOOL_SITE, MJCFModel, build_mjcf

__all__ = ["Contact", "PhysicsWorld"]


@dataclass(frozen=True)
class Contact:
    """One active contact: the two geoms and bodies, where, and how hard.

    ``normal_force_n`` is the normal force [N]; ``force_world_n`` the contact force on
    ``body2`` from ``body1`` in the world (base) frame [N]; ``position_m`` the contact
    point (base frame) [m].
    """

    geom1: str
    geom2: str
    body1: str
    body2: str
    position_m: np.ndarray
    normal_force_n: float
    force_world_n: np.ndarray


class PhysicsWorld:
    """One simulated arm (with fingers), optionally an object and a table.

    Build it with :meth:`build`. Not thread-safe. The world frame is the arm's base frame.
    """

    def __init__(self, mjcf: MJCFModel, config: PhysicsConfig | None = None) -> None:
        import mujoco

        self._mj = mujoco
        self.config = config or PhysicsConfig()
        self.mjcf = mjcf
        self.layout = mjcf.layout
        self.model = mujoco.MjModel.from_xml_string(mjcf.xml)
        self.data = mujoco.MjData(self.model)
        m = self.model

        def joint_id(name: str) -> int:
            return mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)

        def actuator_id(name: str) -> int:
            return mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, name)

        arm_ids = [joint_id(j) for j in self.layout.arm_joints]
        self._arm_qpos = np.array([m.jnt_qposadr[j] for j in arm_ids])
        self._arm_dof = np.array([m.jnt_dofadr[j] for j in arm_ids])
        self._lag_act = np.array([actuator_id(f"{j}_lag") for j in self.layout.arm_joints])
        self._rate_act = np.array([actuator_id(f"{j}_rate") for j in self.layout.arm_joints])
        self._lag_actadr = np.array([m.actuator_actadr[a] for a in self._lag_act])
        self._finger_ids = np.array([joint_id(j) for j in self.layout.finger_joints])
        self._finger_qpos = np.array([m.jnt_qposadr[j] for j in self._finger_ids])
        self._finger_qvel = np.array([m.jnt_dofadr[j] for j in self._finger_ids])
        self._finger_act = np.array(
            [actuator_id(f"finger_{n}") for n in range(1, len(self._finger_ids) + 1)]
        )
        self._finger_open_limit = m.jnt_range[self._finger_ids, 0].copy()
        self._part_qpos = [
            None if name is None else int(m.jnt_qposadr[joint_id(name)])
            for name in self.layout.object_joints
        ]
        self._part_body = [
            mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name)
            for name in self.layout.object_parts
        ]
        self._tool_site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, TOOL_SITE)
        self.velocity_limit = m.actuator_ctrlrange[self._rate_act, 1].copy()
        self.torque_limit = np.asarray(self.config.arm.torque_limit_nm, dtype=float)
        self._substeps = round(self.config.solver.control_period_s / m.opt.timestep)
        self._fingers_closing = False
        for qadr, value in zip(self._part_qpos, self.layout.object_initial, strict=True):
            if qadr is not None:
                self.data.qpos[qadr] = value
        from yoeo_robot.planning.urdf_gen import ARM_SPECS

        self.reset_arm(np.radians(np.array(ARM_SPECS[self.layout.robot].home_deg)))

    @classmethod
    def build(
        cls,
        robot: str = "j2n6s300",
        placed=None,
        table=None,
        config: PhysicsConfig | None = None,
        *,
        locked_parts: Sequence[int] = (),
        arm_q: np.ndarray | None = None,
        lab=None,
    ) -> PhysicsWorld:
        """A world with the arm ``robot``, an optional :class:`~yoeo_robot.sim.world.
        PlacedObject` at its current joint values, an optional
        :class:`~yoeo_robot.sim.world.TableSpec`, and the arm at ``arm_q`` [rad] (Kinova's
        Home by default). ``locked_parts``: part indices that cannot move. ``lab``: a
        lab's errors (:class:`~yoeo_robot.sim.lab.LabErrors`: encoder offsets, link
        lengths, object physics; see :func:`~yoeo_robot.sim.physics.mjcf.build_mjcf`);
        ``arm_q`` and every reading are encoder angles then. None: the exact arm."""
        config = config or PhysicsConfig()
        mjcf = build_mjcf(robot, placed, table, config, locked_parts=locked_parts, lab=lab)
        world = cls(mjcf, config)
        if arm_q is not None:
            world.reset_arm(arm_q)
        return world

    # ----- commands -----------------------------------------------------------------

    def reset_arm(self, q: np.ndarray) -> None:
        """Put the arm at rest at ``q`` (6,) [rad] (for setting up a scene, not a motion)."""
        q = np.asarray(q, dtype=float).reshape(6)
        self.data.qpos[self._arm_qpos] = q
        self.data.qvel[self._arm_dof] = 0.0
        self.data.act[self._lag_actadr] = q
        self.data.ctrl[self._lag_act] = 0.0
        self.data.ctrl[self._rate_act] = 0.0
        self._mj.mj_forward(self.model, self.data)

    def reset_fingers(self, closure: float) -> None:
        """Put the fingers at rest at ``closure`` (0 open .. 1 closed), held there (for
        setting up a scene: the hand a run starts with)."""
        closure = float(np.clip(closure, 0.0, 1.0))
        self.data.qpos[self._finger_qpos] = closure * self.config.hand.travel_rad
        self.data.qvel[self._finger_qvel] = 0.0
        self.set_fingers(closure)
        self._mj.mj_forward(self.model, self.data)

    def set_arm_velocity(self, qdot: np.ndarray) -> np.ndarray:
        """Command joint velocities (6,) [rad/s]; returns what was commanded after clipping
        to the joint speed limits (held until the next command)."""
        qdot = np.clip(
            np.asarray(qdot, dtype=float).reshape(6), -self.velocity_limit, self.velocity_limit
        )
        self.data.ctrl[self._lag_act] = qdot
        self.data.ctrl[self._rate_act] = qdot
        return qdot.copy()

    def hold_arm(self) -> None:
        """Stop and hold the arm where it is measured: zero velocity commands and the
        servos' integrated set-points moved to the measured angles, so a blocked arm stops
        pushing toward where it was told to go (what a driver's stop does)."""
        self.data.ctrl[self._lag_act] = 0.0
        self.data.ctrl[self._rate_act] = 0.0
        self.data.act[self._lag_actadr] = self.data.qpos[self._arm_qpos]

    def set_fingers(self, closure: float) -> None:
        """Finger set-point as a fraction of the travel: 0 open, 1 closed."""
        closure = float(np.clip(closure, 0.0, 1.0))
        self.data.ctrl[self._finger_act] = closure * self.config.hand.travel_rad
        self._fingers_closing = closure > 0.0
        if not self._fingers_closing:
            self.model.jnt_range[self._finger_ids, 0] = self._finger_open_limit

    def close_fingers(self) -> None:
        """Close the hand (each finger stops where it meets something, force-limited)."""
        self.set_fingers(1.0)

    def open_fingers(self) -> None:
        """Open the hand."""
        self.set_fingers(0.0)

    def step(self, duration_s: float) -> None:
        """Advance ``duration_s`` [s], rounded up to whole control ticks."""
        ticks = max(1, int(np.ceil(duration_s / self.config.solver.control_period_s - 1e-9)))
        for _ in range(ticks):
            self._tick()

    def _tick(self) -> None:
        m, d = self.model, self.data
        q = d.qpos[self._arm_qpos]
        lag = self.config.arm.max_lag_rad
        d.act[self._lag_actadr] = np.clip(d.act[self._lag_actadr], q - lag, q + lag)
        if self._fingers_closing and self.config.hand.self_locking:
            # a lead-screw drive holds where it got to: the opening limit follows the finger
            finger_q = d.qpos[self._finger_qpos]
            limit = m.jnt_range[self._finger_ids, 0]
            closed = m.jnt_range[self._finger_ids, 1]
            m.jnt_range[self._finger_ids, 0] = np.minimum(
                np.maximum(limit, finger_q - 0.005), closed - 0.01
            )
        self._mj.mj_step(m, d, nstep=self._substeps)

    # ----- readings -----------------------------------------------------------------

    @property
    def time_s(self) -> float:
        """Simulated time since the start [s]."""
        return float(self.data.time)

    @property
    def arm_q(self) -> np.ndarray:
        """Arm joint angles (6,) [rad, Kinova API angles]."""
        return self.data.qpos[self._arm_qpos].copy()

    @property
    def arm_qdot(self) -> np.ndarray:
        """Arm joint velocities (6,) [rad/s]."""
        return self.data.qvel[self._arm_dof].copy()

    @property
    def arm_torque(self) -> np.ndarray:
        """Total actuator torque on each arm joint (6,) [N m] (clamped to the limits)."""
        return self.data.qfrc_actuator[self._arm_dof].copy()

    @property
    def arm_gravity_free_torque(self) -> np.ndarray:
        """The actuator torque less the arm's gravity and velocity (bias) forces (6,) [N m]:
        what contacts and accelerations ask of the actuators (Kinova's gravity-free angular
        force)."""
        return self.data.qfrc_actuator[self._arm_dof] - self.data.qfrc_bias[self._arm_dof]

    @property
    def finger_q(self) -> np.ndarray:
        """Finger joint angles [rad] (0 open)."""
        return self.data.qpos[self._finger_qpos].copy()

    def object_joint(self, k: int) -> float:
        """Part ``k``'s joint coordinate [m or rad] (0 for a fixed part)."""
        if not 0 <= k < len(self._part_qpos):
            raise IndexError(f"part {k} out of range [0, {len(self._part_qpos) - 1}]")
        qadr = self._part_qpos[k]
        return 0.0 if qadr is None else float(self.data.qpos[qadr])

    def object_joints(self) -> np.ndarray:
        """Every part's joint coordinate (K,) [m or rad]."""
        return np.array([self.object_joint(k) for k in range(len(self._part_qpos))])

    def part_poses(self) -> list[np.ndarray]:
        """``base_T_part`` (4,4) of every object part at the current state."""
        out = []
        for body in self._part_body:
            T = np.eye(4)
            T[:3, :3] = self.data.xmat[body].reshape(3, 3)
            T[:3, 3] = self.data.xpos[body]
            out.append(T)
        return out

    def tool_pose(self) -> np.ndarray:
        """``base_T_tool`` (4,4) of the planner's tool frame."""
        T = np.eye(4)
        T[:3, :3] = self.data.site_xmat[self._tool_site].reshape(3, 3)
        T[:3, 3] = self.data.site_xpos[self._tool_site]
        return T

    def tool_jacobian(self) -> np.ndarray:
        """Tool Jacobian (6,6) in the base frame at the tool point: rows linear [m/rad],
        then angular [rad/rad]; columns the arm joints."""
        jacp = np.zeros((3, self.model.nv))
        jacr = np.zeros((3, self.model.nv))
        self._mj.mj_jacSite(self.model, self.data, jacp, jacr, self._tool_site)
        return np.vstack([jacp[:, self._arm_dof], jacr[:, self._arm_dof]])

    def contacts(self) -> list[Contact]:
        """Every active contact (see :class:`Contact`)."""
        mj, m, d = self._mj, self.model, self.data
        out = []
        wrench = np.zeros(6)
        for i in range(d.ncon):
            c = d.contact[i]
            mj.mj_contactForce(m, d, i, wrench)
            frame = c.frame.reshape(3, 3)  # rows: normal, tangent 1, tangent 2
            g1, g2 = int(c.geom1), int(c.geom2)
            out.append(
                Contact(
                    geom1=mj.mj_id2name(m, mj.mjtObj.mjOBJ_GEOM, g1) or str(g1),
                    geom2=mj.mj_id2name(m, mj.mjtObj.mjOBJ_GEOM, g2) or str(g2),
                    body1=mj.mj_id2name(m, mj.mjtObj.mjOBJ_BODY, m.geom_bodyid[g1]) or "",
                    body2=mj.mj_id2name(m, mj.mjtObj.mjOBJ_BODY, m.geom_bodyid[g2]) or "",
                    position_m=c.pos.copy(),
                    normal_force_n=float(wrench[0]),
                    force_world_n=frame.T @ wrench[:3],
                )
            )
        return out

    def finger_force_n(self) -> float:
        """Sum of the normal forces the fingers exert on anything [N]."""
        return float(
            sum(
                c.normal_force_n
                for c in self.contacts()
                if c.body1.startswith("finger_") or c.body2.startswith("finger_")
            )
        )

    def state(self) -> np.ndarray:
        """The full physics state (time, positions, velocities, activations) as one vector,
        for determinism checks and snapshots."""
        d = self.data
        return np.concatenate([[d.time], d.qpos, d.qvel, d.act])
