"""Seeded simulators of hand-eye data, for tests, benchmarks, examples and the sample data.

One package for every kind of simulated data, with one set of conventions:

- :mod:`~axxb_cv.synthetic.scenes`: stations of a calibration (``random_scene``, OpenCV's own
  test scenes ``opencv_scene``, and the degenerate ``parallel_axis_scene`` and
  ``pure_translation_scene``), as :class:`Scene`;
- :mod:`~axxb_cv.synthetic.trajectory`: a long smooth recording (``continuous_trajectory``),
  the case of data selection;
- :mod:`~axxb_cv.synthetic.corruption`: gross errors (``corrupt_poses``: swapped and flipped
  camera poses), the case of outlier rejection;
- :mod:`~axxb_cv.synthetic.drift`: camera poses measured by chaining noisy frame-to-frame
  motions, as visual odometry gives them (``drifting_poses``: random-walk drift), the case of
  robust estimation under drift;
- :mod:`~axxb_cv.synthetic.streams`: two asynchronous pose streams of one session on clocks
  that differ by an offset (``simulate_streams``), with jitter, drops and a gap, the case of
  :mod:`axxb_cv.association`;
- :mod:`~axxb_cv.synthetic.robot_world`: robot-world scenes (``A_i X = Z B_i``) drawn like
  OpenCV's accuracy test (``opencv_robot_world_scene``);
- :mod:`~axxb_cv.synthetic.rigs`: a simulated UR5 rig with realistic noise (``rig_scene``,
  ``random_rig_scene``): flange-twist, joint-encoder and kinematic-model robot errors,
  anisotropic and PnP camera errors (``simulate_pnp``), optional Student-t tails, and the
  arm's kinematics (``forward_kinematics``, ``body_jacobian``, ``UR5_DH``).

Conventions: frames use OpenCV's names (``T_gripper2base`` maps gripper to base coordinates);
eye-in-hand ``G_i X C_i = Y`` with ``G`` gripper2base, ``C`` target2cam, ``X`` cam2gripper and
``Y`` target2base; ``setup="eye_in_hand" | "eye_to_hand"``; lengths in metres unless ``scale``
says otherwise; measurement noise is drawn after the geometry (changing only the noise keeps
the noise-free path), and perturbs a pose in the frame it is expressed in: a camera's
measurement ``C = target2cam`` becomes ``exp(hat(w)) R_C`` and ``t_C + v`` (rotation and
translation noise in the camera frame), a robot pose likewise in the base frame, with ``w`` and
``v`` Gaussian per component; OpenCV's test scenes add their rotation noise to the rotation
vector instead, as OpenCV's test does, and the rig simulator's models are not of this kind
(robot errors in the flange frame, through the joints or the kinematic model; camera errors
correlated, anisotropic or from PnP; optionally heavy-tailed), each documented in
:mod:`~axxb_cv.synthetic.rigs`.  ``random_state`` (None, an int or a
``numpy.random.Generator``) is normalised with ``numpy.random.default_rng``.
"""
from .corruption import corrupt_poses
from .drift import DriftingPoses, drifting_poses
from .rigs import (
    CAMERA_NOISE_MODELS,
    ROBOT_NOISE_MODELS,
    UR5_DH,
    DHParameters,
    PnPCamera,
    body_jacobian,
    camera_covariance,
    forward_kinematics,
    kinematic_absorption,
    dh_error_modes,
    perturb_dh,
    random_rig_scene,
    rig_scene,
    simulate_pnp,
)
from .robot_world import RobotWorldScene, opencv_robot_world_scene
from .scenes import Scene, opencv_scene, parallel_axis_scene, pure_translation_scene, random_scene
from .streams import SimulationTruth, simulate_streams
from .trajectory import ContinuousTrajectory, continuous_trajectory

__all__ = [
    "Scene", "opencv_scene", "random_scene", "parallel_axis_scene", "pure_translation_scene",
    "ContinuousTrajectory", "continuous_trajectory", "corrupt_poses", "simulate_streams",
    "SimulationTruth", "DHParameters", "UR5_DH", "forward_kinematics", "body_jacobian",
    "perturb_dh", "kinematic_absorption", "dh_error_modes", "PnPCamera", "camera_covariance", "simulate_pnp", "rig_scene",
    "random_rig_scene", "ROBOT_NOISE_MODELS", "CAMERA_NOISE_MODELS",
]
__all__ += ["DriftingPoses", "drifting_poses", "RobotWorldScene", "opencv_robot_world_scene"]
