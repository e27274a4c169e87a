"""The run's physical world (``run --mock-arm --world physics``): build, execute, judge.

The sim scene's object, the table and the arm become a MuJoCo world
(:class:`~yoeo_robot.sim.physics.PhysicsWorld`, with the world seed's lab errors), the run's
arm is the physics backend on it (:func:`~yoeo_robot.drivers.physics.open_physics_driver`, the
same safety layer as every arm, with the joint-torque limit on), and a
:class:`~yoeo_robot.sim.physics.timeline.TimelineRecorder` samples the world after every
control tick. After the run :func:`judge` asks the world what happened to the part
(:func:`~yoeo_robot.sim.physics.judge.judge_physical`); the kinematic check of the same
measured joint log is kept beside it, so the two can be compared.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from yoeo_robot.run.settle import SETTLE_S, build_world, settle

if TYPE_CHECKING:
    from yoeo_robot.planning.planner import TaskPlan
    from yoeo_robot.run.execute import SegmentRun
    from yoeo_robot.run.resources import RunResources
    from yoeo_robot.run.stages import SimScene

__all__ = ["SETTLE_S", "PhysicalRun", "aimed_part", "open_physical_run", "settle"]

MOMENTS = ("before grasp", "at grasp", "end")
"""The moments a physics run's picture shows."""


@dataclass(eq=False)
class PhysicalRun:
    """One run's physics world, its arm, and what was recorded.

    Attributes:
        world: the :class:`~yoeo_robot.sim.physics.PhysicsWorld`.
        arm: the physics arm (connected).
        scene: the sim scene it was built from.
        joints_start: every part's joint coordinate when the world was built.
        recorder: the timeline recorder (made by :meth:`follow`, once the aimed part is known).
        aimed: the true part the plan aims at (None before :meth:`follow`).
        segments: simulated start and end time of each executed segment, by name [s].
    """

    world: Any
    arm: Any
    scene: SimScene
    joints_start: np.ndarray
    recorder: Any = None
    aimed: int | None = None
    target_class: str = ""
    segments: dict[str, list[float]] = field(default_factory=dict)

    def arm_meshes(self) -> list:
        """The arm and fingers where they stand now (trimesh meshes, base frame), for the
        camera: in this world the arm occludes what it stands in front of."""
        from yoeo_robot.sim.physics.render import arm_meshes

        return arm_meshes(self.world)

    def follow(self, part: int | None, target_class: str) -> None:
        """Record a timeline of ``part`` (of the task's ``target_class``) from now on
        (every control tick), instead of the part followed before."""
        from yoeo_robot.sim.physics.timeline import TimelineRecorder

        if self.recorder is not None:  # a new target after an empty grasp: follow that one
            self.arm.tick_listeners.remove(self.recorder.sample)
        self.aimed = part
        self.target_class = target_class
        self.recorder = TimelineRecorder(self.world, part)
        self.arm.tick_listeners.append(self.recorder.sample)

    def on_segment(self, name: str, event: str) -> None:
        """Note a segment's start or end (``event``) at the world's time; the picture's
        moments are marked at the reach's start, after the grasp and at the end."""
        now = float(self.world.time_s)
        if event == "start":
            self.segments[name] = [now, now]
            if name == "reach" and self.recorder is not None:
                self.recorder.mark(MOMENTS[0])
        else:
            self.segments.setdefault(name, [now, now])[1] = now
            if self.recorder is not None and name == self._grasp_segment():
                self.recorder.mark(MOMENTS[1])

    def _grasp_segment(self) -> str:
        return "grasp" if "grasp" in self.segments else "reach"

    def finish(self) -> None:
        """Mark the end (after the last segment)."""
        if self.recorder is not None:
            self.recorder.mark(MOMENTS[2])

    def judge(self, target_class: str, runs: list[SegmentRun], error: BaseException | None) -> Any:
        """The physical check of the run (see :mod:`yoeo_robot.sim.physics.judge`)."""
        from yoeo_robot.sim.physics.judge import judge_physical

        timeline = None if self.recorder is None else self.recorder.timeline()
        grasp = self.segments.get("grasp")
        motion = self.segments.get("motion")
        completed = any(r.name == "motion" and r.status == "completed" for r in runs)
        return judge_physical(
            target_class,
            self.scene.placed,
            self.joints_start,
            self.world.object_joints(),
            aimed_part=self.aimed,
            timeline=timeline,
            grasp_closed_s=None if grasp is None else grasp[1],
            motion_window_s=None if motion is None else (motion[0], motion[1]),
            released_s=None if "release" not in self.segments else self.segments["release"][1],
            stop_reason=getattr(error, "reason", None),
            motion_completed=completed,
        )

    def draw(self, path, *, title: str = "") -> None:
        """The run's physics picture (:func:`~yoeo_robot.sim.physics.pictures.
        draw_physical_run`): the scene at :data:`MOMENTS`, the part's joint against its
        threshold and the finger force over time."""
        from yoeo_robot.sim.physics.pictures import draw_physical_run
        from yoeo_robot.simcheck import CRITERIA

        timeline = self.recorder.timeline()
        criteria = CRITERIA.get(self.target_class)
        draw_physical_run(
            path,
            self.scene.world,
            self.world,
            self.scene.placed,
            timeline,
            moments=[m for m in MOMENTS if any(k.name == m for k in timeline.marks)],
            threshold=None if criteria is None else float(criteria.min_motion),
            segments=[(name, times[0]) for name, times in self.segments.items()],
            title=title,
        )

    def record_verdict(
        self,
        target_class: str,
        runs: list[SegmentRun],
        error: BaseException | None,
        record: Any,
        report: dict[str, Any],
    ) -> Any:
        """Finish, judge (:meth:`judge`) and write the verdict: ``report["sim_check"]``
        (world ``physics``) and ``sim_check.json``, ``report["physics"]`` (:meth:`summary`)
        and ``physics_timeline.csv`` in ``record``; returns the check. What ``run --world
        physics`` and ``replay --world physics`` both write."""
        self.finish()
        check = self.judge(target_class, runs, error)
        verdict = {"world": "physics", **check.to_dict()}
        report["sim_check"] = verdict
        report["physics"] = self.summary()
        record.attempt(lambda: record.write_json("sim_check.json", verdict, key="sim_check"))
        if self.recorder is not None:
            timeline = self.recorder.timeline()
            record.attempt(
                lambda: record.write_with(
                    "physics_timeline.csv", timeline.write_csv, key="timeline"
                )
            )
        return check

    def summary(self) -> dict[str, Any]:
        """What the run record keeps of the world (plain values)."""
        out: dict[str, Any] = {
            "simulated_time_s": round(float(self.world.time_s), 3),
            "joints_start": np.round(self.joints_start, 6).tolist(),
            "joints_end": np.round(self.world.object_joints(), 6).tolist(),
            "aimed_part": self.aimed,
            "segments_s": {k: [round(v[0], 3), round(v[1], 3)] for k, v in self.segments.items()},
            "peak_torque_nm": np.round(self.arm.peak_torque_nm, 3).tolist(),
        }
        lab = getattr(self.scene.world, "lab", None)
        if lab is not None and hasattr(lab, "describe"):
            out["lab_errors"] = lab.describe()
        return out


def open_physical_run(res: RunResources, scene: SimScene, q_start: np.ndarray) -> PhysicalRun:
    """Build the physics world of ``scene`` with the arm at ``q_start`` [rad] (the fingers in
    the task's pre-shape, when it has one), let it settle (:func:`settle`: ``scene``'s joint
    values become those the parts rest at) and connect the physics arm on it, with the run's
    driver sections (safety, control, gripper)."""
    from yoeo_robot.drivers.physics import PhysicsDriverConfig, open_physics_driver

    world = build_world(res, scene.world, scene.placed, q_start)
    source = res.driver_config
    config = PhysicsDriverConfig(
        robot=source.robot,
        home_deg=source.home_deg,
        safety=source.safety,
        control=source.control,
        gripper=source.gripper,
    )
    settle(world, scene)
    arm = open_physics_driver(world, config, fk=res.robot.fk, home_q=res.robot.home_q)
    arm.connect()
    return PhysicalRun(world, arm, scene, world.object_joints())


def aimed_part(target_class: str, placed: Any, plan: TaskPlan, fk: Any) -> int | None:
    """The true part of ``target_class`` nearest the plan's grasp (the tool at the end of
    the reach, planner kinematics): the part the run means to act on."""
    from yoeo_robot.parts import CLASS_IDS
    from yoeo_robot.simcheck import CRITERIA, grasp_points, nearest_part

    reach = next((s for s in plan.segments if s.name == "reach"), None)
    if reach is None or reach.trajectory is None:
        return placed.target_part
    T = fk(reach.trajectory.q[-1])
    tool = T[:3, 3]
    criteria = CRITERIA.get(target_class)
    if criteria is not None:
        nearest = nearest_part(
            placed, target_class, criteria.feature, grasp_points(criteria.feature, T)
        )
        return None if nearest is None else nearest[0]
    # a class without a check has no grasp feature: the part whose centre is nearest
    cid = CLASS_IDS[target_class]
    candidates = [k for k, p in enumerate(placed.obj.parts) if p.class_id == cid]
    if not candidates:
        return None
    return min(candidates, key=lambda k: float(np.linalg.norm(placed.base_T_part(k)[:3, 3] - tool)))
