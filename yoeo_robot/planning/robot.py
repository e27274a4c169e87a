"""The arm's kinematic model on Pinocchio, loaded from the generated URDFs.

Joint vectors ``q`` in this project are Kinova API angles in radians (6,). Pinocchio stores a
continuous joint as (cos, sin), so its configuration has nq = 10 for the n-wrist (4 continuous
joints) while nv = 6; :meth:`RobotModel.to_pin` and :meth:`RobotModel.from_pin` are the only
places that convert between the two, and any step in Pinocchio's space goes through
``pin.integrate``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from yoeo_robot.errors import InputError
from yoeo_robot.geometry import wrap_to_pi
from yoeo_robot.planning.urdf_gen import (
    ARM_SPECS,
    DEFAULT_ROBOT,
    FINGERS_LINK,
    JOINT_NAMES,
    LINK_NAMES,
    TOOL_LINK,
    ArmSpec,
    urdf_dir,
)

__all__ = ["COLLISION_LINKS", "RobotModel", "load_robot", "wrap_to_pi"]

COLLISION_LINKS = (*LINK_NAMES, FINGERS_LINK)


class RobotModel:
    """One arm: limits, forward kinematics, Jacobians and the Pinocchio model/data.

    Attributes:
        name: the Kinova type code (``j2n6s300`` ...).
        spec: the :class:`~yoeo_robot.planning.urdf_gen.ArmSpec` it was generated from.
        urdf_path: the URDF file.
        joint_names: ``joint_1`` .. ``joint_6``.
        n_joints: 6.
        lower, upper: API-angle limits [rad]; -inf/+inf for continuous joints.
        velocity_limit: [rad/s]; acceleration_limit: [rad/s^2] (a conservative choice, see
            ``ArmSpec``).
        continuous: bool mask of continuous joints.
        home_q: the ready pose [rad].
        model, data: Pinocchio kinematic model and its data (not thread-safe: one user at
            a time).
        collision_model, collision_data: Pinocchio geometry model of the collision cylinders.
        tool_frame_id: Pinocchio frame id of the tool (grasp centre) frame.
    """

    def __init__(self, spec: ArmSpec, urdf_path: Path) -> None:
        import pinocchio as pin

        self.name = spec.name
        self.spec = spec
        self.urdf_path = urdf_path
        text = urdf_path.read_text(encoding="utf-8")
        self.model = pin.buildModelFromXML(text)
        self.data = self.model.createData()
        self.collision_model = pin.buildGeomFromUrdfString(
            self.model, text, pin.GeometryType.COLLISION
        )
        self.collision_data = pin.GeometryData(self.collision_model)
        self.joint_names = JOINT_NAMES
        self.n_joints = len(JOINT_NAMES)
        self.continuous = np.array(spec.continuous, dtype=bool)
        self.lower = np.array(
            [-np.inf if lo is None else np.radians(lo) for lo in spec.lower_deg], dtype=float
        )
        self.upper = np.array(
            [np.inf if hi is None else np.radians(hi) for hi in spec.upper_deg], dtype=float
        )
        self.velocity_limit = np.radians(np.array(spec.velocity_deg_s, dtype=float))
        self.acceleration_limit = np.radians(np.array(spec.acceleration_deg_s2, dtype=float))
        self.home_q = np.radians(np.array(spec.home_deg, dtype=float))
        self.tool_frame_id = self.model.getFrameId(TOOL_LINK)
        self.corrections: dict | None = None  # a calibration's (see with_corrections)
        self.link_frame_ids = {name: self.model.getFrameId(name) for name in COLLISION_LINKS}
        # pinocchio joint index and q slot for each API joint, in order
        self._joint_ids = [self.model.getJointId(name) for name in JOINT_NAMES]
        self._idx_q = np.array([self.model.joints[j].idx_q for j in self._joint_ids])
        self._idx_v = np.array([self.model.joints[j].idx_v for j in self._joint_ids])
        self._nq2 = np.array([self.model.joints[j].nq == 2 for j in self._joint_ids])
        self._cos_slots = self._idx_q[self._nq2]
        # integer index arrays: fancy indexing with them is cheaper than with masks
        self._sin_slots = self._cos_slots + 1
        self._cont_idx = np.flatnonzero(self._nq2)
        self._bounded_idx = np.flatnonzero(~self._nq2)
        self._bounded_slots = self._idx_q[self._bounded_idx]
        if not np.array_equal(self._nq2, self.continuous):
            raise InputError(
                "continuous joints in the URDF differ from the arm spec",
                path=urdf_path,
            )
        if not np.array_equal(self._idx_v, np.arange(self.n_joints)):
            raise InputError("unexpected joint order in the URDF", path=urdf_path)

    # conversions -------------------------------------------------------------------------

    def to_pin(self, q: np.ndarray) -> np.ndarray:
        """Pinocchio configuration (nq,) from API angles (6,) [rad]."""
        q = np.asarray(q, dtype=float).reshape(self.n_joints)
        out = np.empty(self.model.nq)
        cont = q[self._cont_idx]
        out[self._cos_slots] = np.cos(cont)
        out[self._sin_slots] = np.sin(cont)
        out[self._bounded_slots] = q[self._bounded_idx]
        return out

    def to_pin_many(self, q: np.ndarray) -> np.ndarray:
        """Pinocchio configurations (N, nq) from API angles (N, 6) [rad]."""
        q = np.asarray(q, dtype=float).reshape(-1, self.n_joints)
        out = np.empty((len(q), self.model.nq))
        cont = q[:, self._cont_idx]
        out[:, self._cos_slots] = np.cos(cont)
        out[:, self._sin_slots] = np.sin(cont)
        out[:, self._bounded_slots] = q[:, self._bounded_idx]
        return out

    def from_pin(self, q_pin: np.ndarray, near: np.ndarray | None = None) -> np.ndarray:
        """API angles (6,) [rad] from a Pinocchio configuration.

        Continuous joints come back on the branch nearest ``near`` (default: [-pi, pi)).
        """
        q_pin = np.asarray(q_pin, dtype=float)
        q = np.zeros(self.n_joints)
        for i in range(self.n_joints):
            k = self._idx_q[i]
            q[i] = np.arctan2(q_pin[k + 1], q_pin[k]) if self._nq2[i] else q_pin[k]
        if near is not None:
            q = self.wrap_near(q, near)
        return q

    def integrate(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """``q`` stepped by the joint displacement ``dq`` (6,) [rad], via ``pin.integrate``.

        The continuous joints keep their branch (the result is unwrapped near ``q``).
        """
        import pinocchio as pin

        stepped = pin.integrate(self.model, self.to_pin(q), np.asarray(dq, dtype=float))
        return self.from_pin(stepped, near=np.asarray(q, dtype=float) + dq)

    def wrap_near(self, q: np.ndarray, reference: np.ndarray) -> np.ndarray:
        """``q`` with each continuous joint moved by whole turns to the branch nearest
        ``reference`` [rad]; bounded joints are unchanged."""
        q = np.array(q, dtype=float)
        reference = np.asarray(reference, dtype=float)
        m = self.continuous
        q[m] = reference[m] + wrap_to_pi(q[m] - reference[m])
        return q

    # limits ------------------------------------------------------------------------------

    def within_limits(self, q: np.ndarray, margin_rad: float = 0.0) -> bool:
        """Whether every bounded joint lies inside its limits shrunk by ``margin_rad``."""
        q = np.asarray(q, dtype=float)
        return bool(np.all(q >= self.lower + margin_rad) and np.all(q <= self.upper - margin_rad))

    def limit_violations(self, q: np.ndarray, margin_rad: float = 0.0) -> list[str]:
        """Human-readable list of limit violations of ``q`` (empty if none)."""
        q = np.asarray(q, dtype=float)
        out = []
        for i, name in enumerate(self.joint_names):
            lo, hi = self.lower[i] + margin_rad, self.upper[i] - margin_rad
            if q[i] < lo or q[i] > hi:
                out.append(
                    f"{name}={np.degrees(q[i]):.1f} deg outside "
                    f"[{np.degrees(lo):.1f}, {np.degrees(hi):.1f}] deg"
                )
        return out

    def clamp(self, q: np.ndarray, margin_rad: float = 0.0) -> np.ndarray:
        """``q`` clipped into the limits shrunk by ``margin_rad`` [rad]."""
        return np.clip(np.asarray(q, dtype=float), self.lower + margin_rad, self.upper - margin_rad)

    def with_corrections(
        self,
        offsets_rad: dict[int, float] | None = None,
        length_delta_m: dict[int, float] | None = None,
    ) -> RobotModel:
        """A copy of this model with a calibration's kinematic corrections: link ``k``
        (1-based, Kinova's actuator numbers) turns by ``q_k + offsets_rad[k]`` when the
        encoder reads ``q_k``, and joint ``k``'s URDF origin is ``length_delta_m[k]``
        longer along its own direction (see :mod:`yoeo_robot.calibration.joint_offsets`).
        The joint angles stay the encoder's, so limits and drivers are unchanged; forward
        kinematics, IK, Jacobians and collision geometry follow the corrected chain. This
        model is left as it was."""
        import copy

        import pinocchio as pin

        out = copy.copy(self)
        out.model = self.model.copy()
        for k, offset in (offsets_rad or {}).items():
            j = out.model.getJointId(self.joint_names[int(k) - 1])
            # the joint turns about its own z (every joint of the generated URDF does)
            turn = pin.SE3(pin.utils.rpyToMatrix(0.0, 0.0, float(offset)), np.zeros(3))
            out.model.jointPlacements[j] = out.model.jointPlacements[j] * turn
        for k, delta in (length_delta_m or {}).items():
            j = out.model.getJointId(self.joint_names[int(k) - 1])
            t = np.array(out.model.jointPlacements[j].translation)
            length = float(np.linalg.norm(t))
            if length > 1e-9:
                out.model.jointPlacements[j].translation = t * (1.0 + float(delta) / length)
        out.data = out.model.createData()
        out.collision_data = pin.GeometryData(self.collision_model)
        out.corrections = {
            "offset_deg": {int(k): float(np.degrees(v)) for k, v in (offsets_rad or {}).items()},
            "length_delta_mm": {int(k): float(v) * 1e3 for k, v in (length_delta_m or {}).items()},
        }
        return out

    # kinematics --------------------------------------------------------------------------

    def fk(self, q: np.ndarray) -> np.ndarray:
        """``base_T_tool`` (4,4) at API angles ``q`` [rad]."""
        import pinocchio as pin

        pin.forwardKinematics(self.model, self.data, self.to_pin(q))
        return pin.updateFramePlacement(self.model, self.data, self.tool_frame_id).homogeneous

    def link_poses(self, q: np.ndarray) -> dict[str, np.ndarray]:
        """``base_T_link`` (4,4) of every link (and ``tool``) at ``q`` [rad]."""
        import pinocchio as pin

        pin.framesForwardKinematics(self.model, self.data, self.to_pin(q))
        poses = {
            name: self.data.oMf[fid].homogeneous.copy() for name, fid in self.link_frame_ids.items()
        }
        poses[TOOL_LINK] = self.data.oMf[self.tool_frame_id].homogeneous.copy()
        return poses

    def tool_jacobian(self, q: np.ndarray, *, local: bool = True) -> np.ndarray:
        """Tool-frame Jacobian (6,6): twist (linear; angular) per joint rate.

        ``local=True`` expresses it in the tool frame, else in the base-aligned frame at the
        tool point. Columns follow the API joints [m/rad, rad/rad].
        """
        import pinocchio as pin

        ref = pin.ReferenceFrame.LOCAL if local else pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        q_pin = self.to_pin(q)
        pin.computeJointJacobians(self.model, self.data, q_pin)
        pin.updateFramePlacements(self.model, self.data)
        return pin.getFrameJacobian(self.model, self.data, self.tool_frame_id, ref)

    def collision_placements(self, q: np.ndarray) -> list[np.ndarray]:
        """``base_T_geometry`` (4,4) of every collision object at ``q``, in model order."""
        import pinocchio as pin

        pin.forwardKinematics(self.model, self.data, self.to_pin(q))
        pin.updateGeometryPlacements(
            self.model, self.data, self.collision_model, self.collision_data
        )
        return [placement.homogeneous.copy() for placement in self.collision_data.oMg]

    def __repr__(self) -> str:
        return f"RobotModel({self.name!r}, nq={self.model.nq}, nv={self.model.nv})"


def load_robot(name: str = DEFAULT_ROBOT) -> RobotModel:
    """Load one of the shipped arms (``j2n6s300`` (default), ``j2s6s300``, ``j2s6s200``).

    Raises :class:`~yoeo_robot.errors.InputError` listing the known names for an unknown one.
    """
    if name not in ARM_SPECS:
        raise InputError(f"unknown robot {name!r} (known: {', '.join(ARM_SPECS)})", key="robot")
    path = urdf_dir() / f"{name}.urdf"
    if not path.is_file():
        raise InputError(
            "URDF missing from the package (run python -m yoeo_robot.planning.urdf_gen)",
            path=path,
        )
    return RobotModel(ARM_SPECS[name], path)
