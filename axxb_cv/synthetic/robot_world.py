"""Robot-world scenes (``A_i X = Z B_i`` on absolute poses) drawn like OpenCV's accuracy test.

Conventions of :func:`axxb_cv.calibrate_robot_world_hand_eye`: ``A_i`` world2cam (the
camera's measurement of the world frame, e.g. a calibration target), ``B_i`` base2gripper,
``X`` base2world and ``Z`` gripper2cam.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import geometry as geo
from .scenes import opencv_scene

__all__ = ["RobotWorldScene", "opencv_robot_world_scene"]

@dataclass(frozen=True, eq=False)
class RobotWorldScene:
    """A synthetic robot-world recording with its ground truth.

    Attributes
    ----------
    T_world2cam : ndarray, shape (n, 4, 4)
        Measured ``A_i`` (with the camera noise, if any).
    T_base2gripper : ndarray, shape (n, 4, 4)
        Measured ``B_i`` (with the robot noise, if any).
    X_true : ndarray, shape (4, 4)
        base2world.
    Z_true : ndarray, shape (4, 4)
        gripper2cam.
    """

    T_world2cam: np.ndarray
    T_base2gripper: np.ndarray
    X_true: np.ndarray
    Z_true: np.ndarray

    def cv2_args(self):
        """``(R_world2cam, t_world2cam, R_base2gripper, t_base2gripper)`` as lists of arrays,
        (3, 3) matrices and (3, 1) translations: how users call ``cv2.calibrateRobotWorldHandEye``."""
        A, B = self.T_world2cam, self.T_base2gripper
        return ([R.copy() for R in A[:, :3, :3]], [t.reshape(3, 1).copy() for t in A[:, :3, 3]],
                [R.copy() for R in B[:, :3, :3]], [t.reshape(3, 1).copy() for t in B[:, :3, 3]])


def opencv_robot_world_scene(n_poses=10, *, noise=False, robot_noise=False, scale=1.0,
                             random_state=None) -> RobotWorldScene:
    """A robot-world scene drawn like OpenCV's eye-in-hand accuracy test.

    OpenCV's tests of ``calibrateRobotWorldHandEye`` are its real-data regression only; its
    synthetic eye-in-hand generator (``simulateDataEyeInHand``, ported as
    :func:`axxb_cv.synthetic.opencv_scene`) draws exactly this problem's data: gripper2base
    ``G_i``, target2cam ``C_i``, cam2gripper and target2base.  Read as eq. (1): ``A_i = C_i``,
    ``B_i = inv(G_i)``, ``X = inv(target2base)``, ``Z = inv(cam2gripper)``.

    Parameters
    ----------
    n_poses : int, default 10
        Stations (OpenCV's test uses 10).
    noise : bool, default False
        OpenCV's camera noise: 0.002 rad added to each component of the world2cam rotation
        vector, 0.005 to each translation component.
    robot_noise : bool, default False
        Also the robot noise OpenCV's generator draws, 0.001 rad on each component of the
        base2gripper rotation vector and 0.001 on each translation component, as its
        eye-to-hand generator applies it (its eye-in-hand generator discards it).
    scale : float, default 1.0
        Multiplies every length of the measured and true poses (1000: millimetres).
    random_state : None, int or numpy.random.Generator

    Returns
    -------
    RobotWorldScene
        Lengths in OpenCV's (metre-like) unit times ``scale``.
    """
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(random_state)
    scene = opencv_scene(n_poses, setup="eye_in_hand", noise=noise, random_state=rng)
    A = scene.T_target2cam.copy()
    B = geo.se3_inverse(scene.T_gripper2base)
    # Drawn whether or not it is applied, so that the flag changes only the robot poses.
    z = rng.standard_normal((2, n_poses, 3))
    if robot_noise:
        rvec = Rotation.from_matrix(B[:, :3, :3]).as_rotvec() + 0.001 * z[0]
        B[:, :3, :3] = Rotation.from_rotvec(rvec).as_matrix()
        B[:, :3, 3] += 0.001 * z[1]
    X, Z = geo.se3_inverse(scene.Y_true), geo.se3_inverse(scene.X_true)
    for T in (A, B, X, Z):
        T[..., :3, 3] *= scale
    return RobotWorldScene(T_world2cam=A, T_base2gripper=B, X_true=X, Z_true=Z)
