"""Seeded synthetic hand-eye scenes, for tests, benchmarks and the sample data.

Every generator returns a :class:`Scene` holding the measurements in OpenCV's calling
convention (ready for ``cv2.calibrateHandEye(scene.R_gripper2base, scene.t_gripper2base,
scene.R_target2cam, scene.t_target2cam)``), the same measurements as homogeneous
matrices for the pythonic API, and the ground truth.

Conventions
-----------
- Frames use OpenCV's names: ``T_a2b`` maps a point from frame ``a`` to frame ``b``
  (``p_b = T_a2b @ p_a``).
- Eye-in-hand: camera on the gripper, static target.  ``X = cam2gripper`` and
  ``T_gripper2base[i] @ X @ T_target2cam[i] = T_target2base`` for every station ``i``;
  motions ``A_ij = inv(G_j) G_i``, ``B_ij = C_j inv(C_i)`` satisfy ``A_ij X = X B_ij``
  (``G = gripper2base``, ``C = target2cam``).
- Eye-to-hand: camera fixed, target on the gripper.  ``X = cam2base`` and
  ``T_gripper2base[i] @ T_target2gripper = X @ T_target2cam[i]``.  OpenCV solves this
  case when it is *given base2gripper in place of gripper2base*; the ``R_gripper2base``
  / ``t_gripper2base`` fields of an eye-to-hand :class:`Scene` therefore hold
  base2gripper (what cv2 must be given), while ``T_gripper2base`` always holds the
  real gripper2base.
- Arrays are float64; a batch of transforms is ``(n, 4, 4)``, rotations ``(n, 3, 3)``,
  translations ``(n, 3)``.
- Randomness: every generator takes ``random_state`` (None, an int or a
  ``numpy.random.Generator``), normalised with ``numpy.random.default_rng``; the
  global generator is never used.  The same seed gives the same scene, and the
  noise is drawn after everything else, so changing only the noise levels (or only
  ``scale``) keeps the noise-free geometry identical.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from .. import geometry as geo
from ..errors import InvalidInputError

__all__ = [
    "Scene",
    "opencv_scene",
    "random_scene",
    "parallel_axis_scene",
    "pure_translation_scene",
]

_SETUPS = ("eye_in_hand", "eye_to_hand")


@dataclass(frozen=True, eq=False)
class Scene:
    """A synthetic hand-eye recording with its ground truth.

    Attributes
    ----------
    R_gripper2base : ndarray, shape (n, 3, 3)
        Robot rotations *as OpenCV must be given them*: gripper2base for
        ``setup == "eye_in_hand"``, but **base2gripper** for ``setup == "eye_to_hand"``
        (OpenCV's rule for the eye-to-hand case).  Includes robot noise, if any.
    t_gripper2base : ndarray, shape (n, 3)
        Robot translations, same convention as `R_gripper2base`, in the scene's
        length unit.
    R_target2cam : ndarray, shape (n, 3, 3)
        Rotations of the target pose in the camera frame (measured, with noise).
    t_target2cam : ndarray, shape (n, 3)
        Translations of the target pose in the camera frame (measured, with noise).
    R_true : ndarray, shape (3, 3)
        Rotation of the true X that ``cv2.calibrateHandEye`` should return:
        cam2gripper (eye-in-hand) or cam2base (eye-to-hand).
    t_true : ndarray, shape (3,)
        Translation of the true X.
    T_gripper2base : ndarray, shape (n, 4, 4)
        The real gripper2base poses for both setups (for eye-to-hand the inverse of
        the `R_gripper2base`/`t_gripper2base` fields), i.e. what the pythonic API
        ``calibrate_hand_eye`` takes.  Measured values: equal to the true poses
        unless the generator adds robot noise.
    T_target2cam : ndarray, shape (n, 4, 4)
        The measured target2cam poses as homogeneous matrices (same data as
        `R_target2cam` and `t_target2cam`).
    X_true : ndarray, shape (4, 4)
        The true X as a homogeneous matrix (cam2gripper or cam2base).
    setup : str
        ``"eye_in_hand"`` or ``"eye_to_hand"``.
    Y_true : ndarray, shape (4, 4)
        The other fixed transform of the scene: target2base (eye-in-hand) or
        target2gripper (eye-to-hand).  Useful for AX = YB / maximum-likelihood tests.
    T_gripper2base_true : ndarray, shape (n, 4, 4), optional
        The noise-free gripper2base poses, when the generator records them (None
        otherwise).  With `T_target2cam_true` they close the loop exactly.
    T_target2cam_true : ndarray, shape (n, 4, 4), optional
        The noise-free target2cam poses, when the generator records them.
    cov_target2cam : ndarray, shape (n, 6, 6), optional
        Covariance of each camera measurement's error ``(w, v)`` with
        ``R_meas = exp(hat(w)) R_true`` and ``t_meas = t_true + v`` (camera frame,
        rotation first; radians and the scene's length unit), when the noise model has
        one.
    cov_gripper2base : ndarray, shape (n, 6, 6), optional
        Covariance of each robot pose's error twist ``xi = (w, v)`` with
        ``T_gripper2base = G_ref se3_exp(xi)`` (flange frame, rotation first; radians and
        the scene's length unit), when the noise model has one; ``G_ref`` is the true pose,
        or the robot's own model of it when that model is wrong (see
        :func:`~axxb_cv.synthetic.rigs.rig_scene`).  It always describes gripper2base, also
        eye-to-hand.
    noise_model : dict, optional
        A description of the noise models and levels that made the scene.
    X_identifiable, Y_identifiable : ndarray, shape (4, 4), optional
        The fixed transforms that the measured poses determine, when they differ from the
        true ones: a robot whose kinematic model is wrong reports poses in which part of
        the model's error is a constant transform at the base or at the flange, which no
        data can tell from X or Y (see :func:`~axxb_cv.synthetic.rigs.kinematic_absorption`).
        Equal to `X_true` and `Y_true` where the generator records them and the robot's
        model is right; None when the generator does not record them.
    """

    R_gripper2base: np.ndarray
    t_gripper2base: np.ndarray
    R_target2cam: np.ndarray
    t_target2cam: np.ndarray
    R_true: np.ndarray
    t_true: np.ndarray
    T_gripper2base: np.ndarray
    T_target2cam: np.ndarray
    X_true: np.ndarray
    setup: str
    Y_true: np.ndarray
    T_gripper2base_true: np.ndarray | None = None
    T_target2cam_true: np.ndarray | None = None
    cov_target2cam: np.ndarray | None = None
    cov_gripper2base: np.ndarray | None = None
    noise_model: dict | None = None
    X_identifiable: np.ndarray | None = None
    Y_identifiable: np.ndarray | None = None

    @property
    def n_poses(self) -> int:
        """Number of stations (robot pose / camera pose pairs)."""
        return int(self.T_target2cam.shape[0])

    def cv2_args(self):
        """The four positional arguments of ``cv2.calibrateHandEye``.

        Returns
        -------
        tuple of ndarray
            ``(R_gripper2base, t_gripper2base, R_target2cam, t_target2cam)``; for an
            eye-to-hand scene the first two are base2gripper, so that cv2 returns
            cam2base.
        """
        return (self.R_gripper2base, self.t_gripper2base, self.R_target2cam, self.t_target2cam)


# --------------------------------------------------------------------------- helpers

def _check_setup(setup):
    if setup not in _SETUPS:
        raise InvalidInputError(f"setup={setup!r} is not valid; expected one of {_SETUPS}")
    return setup


def _check_n(n_poses, minimum=2):
    if isinstance(n_poses, bool) or not isinstance(n_poses, (int, np.integer)) or n_poses < minimum:
        raise InvalidInputError(f"n_poses must be an integer >= {minimum}, got {n_poses!r}")
    return int(n_poses)


def _check_nonneg(name, value):
    value = float(value)
    if not np.isfinite(value) or value < 0:
        raise InvalidInputError(f"{name} must be a finite number >= 0, got {value!r}")
    return value


def _scaled(T, scale):
    """Copy of T with every translation multiplied by `scale`."""
    T = np.array(T, dtype=float, copy=True)
    T[..., :3, 3] *= scale
    return T


def _unit_vectors(rng, n):
    """n directions uniform on the unit sphere (normalised Gaussian draws)."""
    v = rng.standard_normal((n, 3))
    norm = np.linalg.norm(v, axis=1, keepdims=True)
    # A zero draw has probability zero; guard anyway instead of dividing by 0.
    v = np.where(norm > 1e-12, v, np.array([0.0, 0.0, 1.0]))
    return v / np.maximum(norm, 1e-12)


def _random_rigid(rng, half_extent):
    """One uniform random rotation with a translation uniform in a centred box."""
    R = Rotation.random(random_state=rng).as_matrix()
    t = rng.uniform(-half_extent, half_extent, size=3)
    return geo.make_transform(R, t)


def _perturb_rvec_additive(R, sigma, z):
    """OpenCV's test noise: add ``sigma * z`` to the rotation vector of R.

    ``rvec = Rodrigues(R)`` (angle in [0, pi], like scipy's ``as_rotvec``), then
    ``R' = Rodrigues(rvec + sigma * z)``.
    """
    rvec = Rotation.from_matrix(R).as_rotvec()
    return Rotation.from_rotvec(rvec + sigma * z).as_matrix()


def _perturb_left(R, sigma, z):
    """Isotropic rotation noise: ``R' = exp([sigma * z]x) R`` (perturbation in the output frame)."""
    return Rotation.from_rotvec(sigma * z).as_matrix() @ R


def _assemble(setup, X, Y, G, *, rng, cam_rot_sigma, cam_trans_sigma, robot_rot_sigma=0.0,
              robot_trans_sigma=0.0, noise_model="left", scale=1.0, C=None):
    """Complete a scene from its true transforms, then add noise.

    Parameters
    ----------
    setup : {"eye_in_hand", "eye_to_hand"}
    X, Y : ndarray, shape (4, 4)
        True X (cam2gripper / cam2base) and other fixed transform (target2base /
        target2gripper), lengths in unit scale.
    G : ndarray, shape (n, 4, 4)
        True gripper2base poses, unit scale.
    rng : numpy.random.Generator
    cam_rot_sigma, cam_trans_sigma : float
        Noise on target2cam (radians; scene length unit, i.e. after scaling).
    robot_rot_sigma, robot_trans_sigma : float
        Noise on the robot poses as given to cv2 (gripper2base eye-in-hand,
        base2gripper eye-to-hand).
    noise_model : {"left", "opencv"}
        ``"opencv"`` adds the noise to the rotation vector (OpenCV's test),
        ``"left"`` left-multiplies by ``exp(noise)``.
    scale : float
        Multiplies every length of the noise-free scene.
    C : ndarray, shape (n, 4, 4), optional
        True target2cam when already known (otherwise computed from X, Y, G).
    """
    n = G.shape[0]
    if C is None:
        if setup == "eye_in_hand":
            # G_i X C_i = Y  ->  C_i = X^-1 G_i^-1 Y
            C = geo.se3_inverse(X) @ geo.se3_inverse(G) @ Y
        else:
            # G_i Y = X C_i  ->  C_i = X^-1 G_i Y
            C = geo.se3_inverse(X) @ G @ Y
    # cv2's robot input: gripper2base (eye-in-hand) or base2gripper (eye-to-hand),
    # computed at unit scale so that scaling is exact (a multiplication at the end).
    H = G if setup == "eye_in_hand" else geo.se3_inverse(G)

    X_s, Y_s, G_s, C_s, H_s = (_scaled(T, scale) for T in (X, Y, G, C, H))

    # Noise last, always drawn, so the geometry never depends on the noise levels.
    z = rng.standard_normal((4, n, 3))
    perturb = _perturb_rvec_additive if noise_model == "opencv" else _perturb_left
    C_m = C_s.copy()
    if cam_rot_sigma > 0:
        C_m[:, :3, :3] = perturb(C_s[:, :3, :3], cam_rot_sigma, z[0])
    if cam_trans_sigma > 0:
        C_m[:, :3, 3] = C_s[:, :3, 3] + cam_trans_sigma * z[1]
    H_m = H_s.copy()
    robot_noisy = robot_rot_sigma > 0 or robot_trans_sigma > 0
    if robot_rot_sigma > 0:
        H_m[:, :3, :3] = perturb(H_s[:, :3, :3], robot_rot_sigma, z[2])
    if robot_trans_sigma > 0:
        H_m[:, :3, 3] = H_s[:, :3, 3] + robot_trans_sigma * z[3]
    if setup == "eye_in_hand":
        G_m = H_m
    else:
        G_m = geo.se3_inverse(H_m) if robot_noisy else G_s

    return scene_of(setup, H_m, G_m, C_m, X_s, Y_s)


def scene_of(setup, H, G, C, X, Y, **optional) -> Scene:
    """The :class:`Scene` of measured poses: cv2's fields split from ``H`` and ``C``.

    ``H (n, 4, 4)`` is the robot input as cv2 takes it (gripper2base eye-in-hand,
    base2gripper eye-to-hand), ``G`` the gripper2base poses, ``C`` target2cam, ``X`` and ``Y``
    the true fixed transforms; ``optional`` the Scene's optional fields.
    """
    return Scene(
        R_gripper2base=np.ascontiguousarray(H[:, :3, :3]),
        t_gripper2base=np.ascontiguousarray(H[:, :3, 3]),
        R_target2cam=np.ascontiguousarray(C[:, :3, :3]),
        t_target2cam=np.ascontiguousarray(C[:, :3, 3]),
        R_true=X[:3, :3].copy(),
        t_true=X[:3, 3].copy(),
        T_gripper2base=G,
        T_target2cam=C,
        X_true=X,
        setup=setup,
        Y_true=Y,
        **optional,
    )


# --------------------------------------------------------------------------- OpenCV's test

def _opencv_pose(rng, n, theta_deg, t_range):
    """Vectorised ``generatePose`` of OpenCV's test_calibration_hand_eye.cpp (random_sign=true).

    - axis: three draws uniform in [-1, 1), *not normalised* (so the rotation angle
      is ``theta * |axis|``, up to ``sqrt(3) * theta``, exactly as in OpenCV);
    - theta: uniform in ``theta_deg`` (converted to radians) with a random sign;
    - rvec = theta * axis, R = Rodrigues(rvec);
    - each translation component uniform in ``t_range`` with its own random sign.
    """
    axis = rng.uniform(-1.0, 1.0, size=(n, 3))
    theta = np.deg2rad(rng.uniform(theta_deg[0], theta_deg[1], size=n))
    theta = theta * np.copysign(1.0, rng.uniform(-1.0, 1.0, size=n))
    t = rng.uniform(t_range[0], t_range[1], size=(n, 3))
    t = t * np.copysign(1.0, rng.uniform(-1.0, 1.0, size=(n, 3)))
    R = Rotation.from_rotvec(theta[:, None] * axis).as_matrix()
    return geo.make_transform(R, t)


def opencv_scene(n_poses=10, *, setup="eye_in_hand", noise=False, random_state=None,
                 eye_to_hand=None):
    """A scene drawn like OpenCV's own hand-eye accuracy test.

    Reproduces the distributions of ``generatePose`` and
    ``simulateDataEyeInHand`` / ``simulateDataEyeToHand`` in
    ``modules/calib3d/test/test_calibration_hand_eye.cpp`` (opencv/opencv); numpy's
    generator replaces ``cv::RNG``, so the streams differ but the distributions are
    the same (see Notes).  Lengths are in OpenCV's (unit-less, metre-like) units.

    Parameters
    ----------
    n_poses : int, default 10
        Number of stations (OpenCV's test uses 10).
    setup : {"eye_in_hand", "eye_to_hand"}, default "eye_in_hand"
        For ``"eye_to_hand"`` the ``R_gripper2base``/``t_gripper2base`` fields hold
        **base2gripper** (what cv2 must be given) and X is cam2base.
    noise : bool, default False
        Add OpenCV's measurement noise.
    random_state : None, int or numpy.random.Generator
        Seed or generator, normalised with ``numpy.random.default_rng``.
    eye_to_hand : bool, optional
        Another spelling of ``setup="eye_to_hand"`` (True) or ``"eye_in_hand"`` (False);
        when given, it takes precedence over ``setup``.

    Returns
    -------
    Scene
        ``cv2.calibrateHandEye(*scene.cv2_args())`` estimates ``scene.R_true``,
        ``scene.t_true``.

    Notes
    -----
    Each pose is ``rvec = theta * a`` with ``a`` uniform in ``[-1, 1)^3`` (not
    normalised), ``theta`` uniform in a range of degrees with a random sign, and each
    translation component uniform in a positive range with a random sign:

    ============================  ================  ==============
    transform                     theta (deg)       |t_k| range
    ============================  ================  ==============
    eye-in-hand X = cam2gripper   10 .. 50          0.05 .. 0.5
    eye-in-hand target2base       5 .. 85           0.5 .. 3.5
    eye-to-hand X = cam2base      10 .. 50          0.5 .. 3.5
    eye-to-hand target2gripper    5 .. 85           0.05 .. 0.5
    gripper2base (each station)   5 .. 45           0.5 .. 1.5
    ============================  ================  ==============

    Noise (``noise=True``), as in OpenCV: Gaussian noise of standard deviation
    0.002 rad added to each component of the target2cam *rotation vector* and 0.005
    to each translation component.  In eye-to-hand, the base2gripper given to cv2
    also gets 0.001 rad on its rotation vector and 0.001 on its translation.  (In
    OpenCV's eye-in-hand generator the robot noise is applied to a temporary copy
    that is never returned, so the eye-in-hand robot poses are exact; this is
    reproduced.)
    """
    n = _check_n(n_poses)
    if eye_to_hand is not None:
        setup = "eye_to_hand" if eye_to_hand else "eye_in_hand"
    _check_setup(setup)
    eye_to_hand = setup == "eye_to_hand"
    rng = np.random.default_rng(random_state)
    if not eye_to_hand:
        X = _opencv_pose(rng, 1, (10.0, 50.0), (0.05, 0.5))[0]      # cam2gripper
        Y = _opencv_pose(rng, 1, (5.0, 85.0), (0.5, 3.5))[0]        # target2base
    else:
        X = _opencv_pose(rng, 1, (10.0, 50.0), (0.5, 3.5))[0]       # cam2base
        Y = _opencv_pose(rng, 1, (5.0, 85.0), (0.05, 0.5))[0]       # target2gripper
    G = _opencv_pose(rng, n, (5.0, 45.0), (0.5, 1.5))               # gripper2base
    robot_sigma = 0.001 if (noise and eye_to_hand) else 0.0
    return _assemble(
        setup, X, Y, G, rng=rng,
        cam_rot_sigma=0.002 if noise else 0.0,
        cam_trans_sigma=0.005 if noise else 0.0,
        robot_rot_sigma=robot_sigma, robot_trans_sigma=robot_sigma,
        noise_model="opencv",
    )


# --------------------------------------------------------------------------- general scenes

# Geometry of the general scenes, in metres at scale=1.
_NOMINAL_R_TARGET2CAM = np.diag([1.0, -1.0, -1.0])   # Rx(pi): the target faces the camera
_DEPTH = {"eye_in_hand": (0.35, 0.75), "eye_to_hand": (0.8, 1.4)}
# Half-extents of the translation boxes of X and Y.  Eye-to-hand, X's box is that of
# the point the camera looks at (at mid depth), so the target stays in the robot's reach.
_X_EXTENT = {"eye_in_hand": 0.1, "eye_to_hand": 0.5}
_Y_EXTENT = {"eye_in_hand": 0.6, "eye_to_hand": 0.1}


def _check_common(n_poses, setup, rotation_noise, translation_noise, max_angle_deg, scale, n_min=2):
    n = _check_n(n_poses, n_min)
    setup = _check_setup(setup)
    rot = _check_nonneg("rotation_noise", rotation_noise)
    trans = _check_nonneg("translation_noise", translation_noise)
    max_angle = _check_nonneg("max_angle_deg", max_angle_deg)
    if not 0 < max_angle <= 180:
        raise InvalidInputError(f"max_angle_deg must be in (0, 180], got {max_angle_deg!r}")
    scale = float(scale)
    if not np.isfinite(scale) or scale <= 0:
        raise InvalidInputError(f"scale must be a finite number > 0, got {scale!r}")
    return n, setup, rot, trans, max_angle, scale


def _random_X_Y(rng, setup):
    """Random X and Y (unit scale) for the general scenes.

    Eye-in-hand: X = cam2gripper with t in a +-0.1 m box, Y = target2base in a
    +-0.6 m box.  Eye-to-hand: X = cam2base placed so that the point on its optical
    axis at mid depth lies in a +-0.5 m box around the base origin; Y =
    target2gripper in a +-0.1 m box.  Rotations are uniform on SO(3).
    """
    X = _random_rigid(rng, _X_EXTENT[setup])
    Y = _random_rigid(rng, _Y_EXTENT[setup])
    if setup == "eye_to_hand":
        looked_at = X[:3, 3].copy()
        X[:3, 3] = looked_at - X[:3, :3] @ np.array([0.0, 0.0, float(np.mean(_DEPTH[setup]))])
    return X, Y


def random_scene(n_poses, *, setup="eye_in_hand", rotation_noise=0.0, translation_noise=0.0,
                 max_angle_deg=30.0, scale=1.0, random_state=None):
    """A general, well-conditioned scene with the target in view at every station.

    The camera measurements are generated first, as a real recording would look, and the
    robot poses follow from the closure of the loop (see Notes).

    Parameters
    ----------
    n_poses : int
        Number of stations (>= 2; at least 3 for a well-posed problem).
    setup : {"eye_in_hand", "eye_to_hand"}, default "eye_in_hand"
        For ``"eye_to_hand"`` the ``R_gripper2base``/``t_gripper2base`` fields hold
        **base2gripper** (what cv2 must be given) and X is cam2base;
        ``T_gripper2base`` always holds gripper2base.
    rotation_noise : float, default 0.0
        Standard deviation, in radians, of each component of the rotation-vector
        noise ``w`` applied to the target2cam rotations: ``R' = exp([w]x) R``
        (perturbation expressed in the camera frame).
    translation_noise : float, default 0.0
        Standard deviation of the Gaussian noise on each target2cam translation
        component, in the scene's length unit (after `scale`: with ``scale=1000``
        give it in millimetres).
    max_angle_deg : float, default 30.0
        Largest tilt of the target relative to the nominal fronto-parallel view;
        relative motions turn by up to twice this angle.
    scale : float, default 1.0
        Multiplies every length of the scene (1 for metres, 1000 for millimetres).
        The random draws do not depend on it, so scenes that differ only in
        `scale` are exactly scaled copies of each other (before noise).
    random_state : None, int or numpy.random.Generator
        Seed or generator, normalised with ``numpy.random.default_rng``.

    Returns
    -------
    Scene
        The robot poses are exact; only the camera measurements carry noise.

    Notes
    -----
    X (cam2gripper or cam2base) and the other fixed transform (target2base or
    target2gripper) get uniform random rotations and translations in a box
    (eye-in-hand: X +-0.1 m, target2base +-0.6 m; eye-to-hand: target2gripper
    +-0.1 m, and cam2base such that the point 1.1 m along its optical axis lies
    within +-0.5 m of the base origin, so the target stays within reach).  At
    station ``i`` the target origin is at depth 0.35-0.75 m (eye-in-hand) or
    0.8-1.4 m (eye-to-hand) in front of the camera, near the optical axis, and the
    target faces the camera tilted by ``Q_i``: ``R_target2cam[i] = Rx(pi) Q_i^T``,
    where ``Q_i`` turns about an axis uniform on the sphere by an angle uniform in
    ``[max_angle_deg / 4, max_angle_deg]``.  The robot poses follow from the closure
    of the loop, so their rotation axes are as well spread as the ``Q_i``.
    """
    n, setup, rot, trans, max_angle, scale = _check_common(
        n_poses, setup, rotation_noise, translation_noise, max_angle_deg, scale)
    rng = np.random.default_rng(random_state)
    X, Y = _random_X_Y(rng, setup)

    # Camera-first: where the target is seen at each station.
    axes = _unit_vectors(rng, n)
    angles = np.deg2rad(rng.uniform(0.25 * max_angle, max_angle, size=n))
    Q = Rotation.from_rotvec(angles[:, None] * axes).as_matrix()
    lo, hi = _DEPTH[setup]
    depth = rng.uniform(lo, hi, size=n)
    lateral = rng.uniform(-0.1, 0.1, size=(n, 2)) * depth[:, None]   # within ~6 deg of the axis
    R_C = _NOMINAL_R_TARGET2CAM @ np.swapaxes(Q, 1, 2)
    C = geo.make_transform(R_C, np.column_stack([lateral, depth]))

    if setup == "eye_in_hand":
        G = Y @ geo.se3_inverse(C) @ geo.se3_inverse(X)   # G_i X C_i = Y
    else:
        G = X @ C @ geo.se3_inverse(Y)                    # G_i Y = X C_i
    return _assemble(setup, X, Y, G, rng=rng, cam_rot_sigma=rot, cam_trans_sigma=trans,
                     scale=scale, C=C)


def _robot_first_scene(rng, setup, R_rel, n, rot, trans, scale):
    """Scene whose robot poses are ``G_nom [R_rel_i | d_i]`` with translations spread in a box.

    The fixed transforms are chosen so that the nominal station sees the target
    fronto-parallel at 0.5 m (eye-in-hand) or 1.1 m (eye-to-hand).
    """
    X, _ = _random_X_Y(rng, setup)
    G_nom = geo.make_transform(Rotation.random(random_state=rng).as_matrix(),
                               rng.uniform(-0.5, 0.5, 3))
    d = rng.uniform(-0.2, 0.2, size=(n, 3))
    G = G_nom @ geo.make_transform(R_rel, d)
    C_nom = geo.make_transform(_NOMINAL_R_TARGET2CAM, [0.0, 0.0, float(np.mean(_DEPTH[setup]))])
    if setup == "eye_in_hand":
        Y = G_nom @ X @ C_nom                     # target2base
    else:
        Y = geo.se3_inverse(G_nom) @ X @ C_nom    # target2gripper
    return _assemble(setup, X, Y, G, rng=rng, cam_rot_sigma=rot, cam_trans_sigma=trans, scale=scale)


def parallel_axis_scene(n_poses=10, *, setup="eye_in_hand", axis=None, rotation_noise=0.0,
                        translation_noise=0.0, max_angle_deg=30.0, scale=1.0, random_state=None):
    """A degenerate scene: every robot rotation is about one fixed axis.

    Robot poses are ``G_i = G_nom [Rot(axis, theta_i) | d_i]``: the angles
    ``theta_i`` are uniform in ``[-max_angle_deg, max_angle_deg]`` and the
    translations ``d_i`` uniform in a 0.4 m box, so every relative motion
    ``A_ij = inv(G_j) G_i`` turns about `axis` (gripper frame), and the cv2
    eye-to-hand motions built from base2gripper all turn about ``R_nom @ axis``.
    The rotation equations leave X's rotation about that axis free, so the
    general solvers raise ``DegenerateMotionError``; with the translations, X's
    rotation and its translation across the axis are determined and only the
    translation along it is not (:mod:`axxb_cv.restricted_motions`).

    Parameters
    ----------
    n_poses : int, default 10
    setup : {"eye_in_hand", "eye_to_hand"}, default "eye_in_hand"
        As in :func:`random_scene` (eye-to-hand cv2 fields hold base2gripper).
    axis : array_like, shape (3,), optional
        The common rotation axis in the gripper frame (normalised here); random if
        None.
    rotation_noise, translation_noise : float, default 0.0
        Camera measurement noise, as in :func:`random_scene`.
    max_angle_deg : float, default 30.0
    scale : float, default 1.0
    random_state : None, int or numpy.random.Generator

    Returns
    -------
    Scene
    """
    n, setup, rot, trans, max_angle, scale = _check_common(
        n_poses, setup, rotation_noise, translation_noise, max_angle_deg, scale)
    rng = np.random.default_rng(random_state)
    if axis is None:
        a = _unit_vectors(rng, 1)[0]
    else:
        a = np.asarray(axis, dtype=float).reshape(-1)
        if a.shape != (3,) or not np.all(np.isfinite(a)) or np.linalg.norm(a) < 1e-12:
            raise InvalidInputError(f"axis must be a finite non-zero 3-vector, got {axis!r}")
        a = a / np.linalg.norm(a)
    theta = np.deg2rad(rng.uniform(-max_angle, max_angle, size=n))
    R_rel = Rotation.from_rotvec(theta[:, None] * a).as_matrix()
    return _robot_first_scene(rng, setup, R_rel, n, rot, trans, scale)


def pure_translation_scene(n_poses=10, *, setup="eye_in_hand", rotation_noise=0.0,
                           translation_noise=0.0, scale=1.0, random_state=None):
    """A degenerate scene: the robot only translates (every ``G_i`` has the same rotation).

    Robot poses are ``G_i = G_nom [I | d_i]`` with ``d_i`` uniform in a 0.4 m box
    (well spread, so the rotation of X is determined but its translation is not):
    every relative motion is a pure translation, and solvers must raise
    ``DegenerateMotionError``.

    Parameters
    ----------
    n_poses : int, default 10
    setup : {"eye_in_hand", "eye_to_hand"}, default "eye_in_hand"
        As in :func:`random_scene` (eye-to-hand cv2 fields hold base2gripper).
    rotation_noise, translation_noise : float, default 0.0
        Camera measurement noise, as in :func:`random_scene`.
    scale : float, default 1.0
    random_state : None, int or numpy.random.Generator

    Returns
    -------
    Scene
    """
    n, setup, rot, trans, _, scale = _check_common(
        n_poses, setup, rotation_noise, translation_noise, 1.0, scale)
    rng = np.random.default_rng(random_state)
    R_rel = np.broadcast_to(np.eye(3), (n, 3, 3))
    return _robot_first_scene(rng, setup, R_rel, n, rot, trans, scale)
