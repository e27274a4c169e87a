"""The simulated tripod colour camera for ``calibrate --mock-arm``.

Each frame shows the board where the mock arm's tool *truly* holds it: the simulated
joint angles (not the driver's measurement, which may carry encoder noise) through the
robot model and the world's true board mount (:func:`yoeo_robot.sim.world.render_board_image`).
With a lab's errors in the world the true joint angles go through the arm's TRUE geometry
and the image through the camera's TRUE intrinsics, while the camera reports the nominal
ones. A physics arm gives its tool pose directly (``tool_pose``: MuJoCo's tool site, which
carries the lab's encoder offsets and link lengths).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from yoeo_robot.calibration.board import Board
from yoeo_robot.camera import CameraImage, CameraInfo
from yoeo_robot.sim.world import SimWorld, render_board_image

__all__ = ["SimBoardCamera"]


class SimBoardCamera:
    """A :class:`~yoeo_robot.calibration.camera.ColorCamera` rendering the simulated world.

    Args:
        world: the simulated workspace (camera pose and intrinsics, lighting, mount error).
        board: the board on the tool.
        arm: the (mock) arm; ``true_state()`` is used when it has one.
        rng: noise and lighting of the images.
        tool_pose: where the tool truly is now, ``() -> base_T_tool`` (4,4) (a physics
            arm's); None: the true joint angles through the world's arm geometry.
    """

    def __init__(
        self,
        world: SimWorld,
        board: Board,
        arm,
        rng: np.random.Generator,
        *,
        tool_pose: Callable[[], np.ndarray] | None = None,
    ) -> None:
        self.world = world
        self.board = board
        self.arm = arm
        self.rng = rng
        self.tool_pose = tool_pose
        self.info = CameraInfo(
            serial=world.camera_serial,
            model="simulated tripod camera (pinhole, no distortion)",
            intrinsics=world.intrinsics,
            dist_coeffs=np.zeros(5),
        )

    @property
    def truth_base_T_camera(self) -> np.ndarray:
        """The true camera pose the calibration is measured against."""
        return self.world.base_T_camera

    def _true_q(self) -> np.ndarray:
        true_state = getattr(self.arm, "true_state", None)
        if true_state is not None:
            return true_state()[0]
        return self.arm.read_state().q

    def grab(self) -> CameraImage:
        if self.tool_pose is not None:
            image, _ = render_board_image(
                self.world, None, self.board, self.rng, base_T_tool=self.tool_pose()
            )
        else:
            image, _ = render_board_image(self.world, self._true_q(), self.board, self.rng)
        return CameraImage(image, self.info, float(self.arm.clock.now()))

    def close(self) -> None:
        """Nothing to release."""
