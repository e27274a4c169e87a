"""A simulated object brought to rest in its physics world before anything judges or sees it.

:func:`settle` runs the physics world with the arm holding still until no part moves (a
bucket handle standing up falls onto its rim, a lid left ajar closes), then gives the scene's
object the joint values its parts rest at; :func:`settle_placed` does so for a drawn object
before the scene's tests judge it (:func:`yoeo_robot.run.stages.sim_scene`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from yoeo_robot.run.resources import RunResources

__all__ = [
    "SETTLE_MAX_S",
    "SETTLE_REST",
    "SETTLE_S",
    "SETTLE_STEP_S",
    "build_world",
    "settle",
    "settle_placed",
]


def build_world(res: RunResources, sim_world: Any, placed: Any, q_start: np.ndarray) -> Any:
    """The physics world of ``placed`` on ``sim_world``'s table, its lab errors, the arm at
    ``q_start`` with the fingers in the task's pre-shape."""
    from yoeo_robot.sim.physics import PhysicsWorld

    kwargs: dict[str, Any] = {}
    lab = getattr(sim_world, "lab", None)
    if lab is not None:
        kwargs["lab"] = lab
    world = PhysicsWorld.build(res.robot.name, placed, sim_world.table, arm_q=q_start, **kwargs)
    # the hand starts in the task's pre-shape: fully open it spans about 21 cm, beyond the
    # planner's finger cylinder that the start pose was checked with
    preshape = res.task.gripper.preshape
    if preshape is not None:
        world.reset_fingers(preshape)
    return world


def settle_placed(res: RunResources, sim_world: Any, placed: Any, q_start: np.ndarray) -> float:
    """Let ``placed`` come to rest in its physics world (:func:`settle`) and give it the
    joint values it rests at, before the scene's tests judge it: a drawn bucket handle that
    gravity lays flat on its rim is judged lying there. Returns the largest move [rad or m]."""
    from types import SimpleNamespace

    world = build_world(res, sim_world, placed, q_start)
    states = np.asarray(placed.obj.joint_states, dtype=float).copy()
    moved = settle(world, SimpleNamespace(placed=placed, states=states))
    return float(np.max(np.abs(moved), initial=0.0))


SETTLE_S = 1.0
"""How long the physics world runs at least, the arm holding still, before the camera's
view: a part that gravity moves (a bucket handle standing up falls onto the rim, a lid left
ajar closes) comes to rest first [s] ..."""
SETTLE_MAX_S = 5.0
"""... and at most, while a part still moves [s] ..."""
SETTLE_STEP_S = 0.25
"""... checked every this long [s] ..."""
SETTLE_REST = 1e-3
"""... until no joint moved more than this over the last check [rad or m]: a bucket handle
held by stiction at 1.0 s could still be falling onto its rim as the arm set off (4 of the
10 hinge_handle failures on dev seeds 8100-8129 began so)."""


def settle(
    world: Any, scene: Any, duration_s: float = SETTLE_S, max_s: float = SETTLE_MAX_S
) -> np.ndarray:
    """Run ``world`` with the arm holding for ``duration_s``, then on while a part still
    moves (up to ``max_s``), then give the scene's object the joint values its parts came to
    rest at (``scene``: a SimScene, its ``placed`` object and ``states``; the capture renders
    those, and the checks start from them); returns how far each part moved [m or rad]."""
    before = world.object_joints()
    world.hold_arm()
    world.step(duration_s)
    elapsed = duration_s
    last = world.object_joints()
    while elapsed < max_s:
        world.step(SETTLE_STEP_S)
        elapsed += SETTLE_STEP_S
        now = world.object_joints()
        moved = float(np.max(np.abs(now - last), initial=0.0))
        last = now
        if moved <= SETTLE_REST:
            break
    after = world.object_joints()
    obj = scene.placed.obj
    for k, value in enumerate(after):
        obj.set_joint_state(k, float(value), clip=True)
    scene.states[:] = np.asarray(obj.joint_states, dtype=float)
    return after - before
