"""Seeded simulation of a real calibration rig: a UR5-like arm, a camera and a chessboard.

The scenes of :mod:`~axxb_cv.synthetic.scenes` perturb every pose with isotropic Gaussian
noise.  Real rigs do not: a robot's reported pose is wrong in the flange frame, through its
joint encoders and through its kinematic model (smooth, pose-dependent, systematic errors);
a pose estimated by PnP from a planar target is several times worse along the optical axis
than across it, its rotation errors are correlated with its lateral translation errors,
and a lens distortion left out of the model or a corner detector's bias adds an error that
does not average out.  This module simulates those models, with optional heavy tails, and
assembles them into :class:`~axxb_cv.synthetic.scenes.Scene` objects (:func:`rig_scene`,
:func:`random_rig_scene`).

Models
------
Robot noise (on the gripper2base pose ``G`` the robot reports):

- ``"twist"``: ``G_meas = G se3_exp(xi)``, a twist ``xi = (w, v)`` in the flange frame;
- ``"joints"``: ``G_meas = FK(q + e)``, encoder noise ``e`` through the kinematics;
- ``"kinematic"``: the real arm is a perturbed DH model, ``G = FK_true(q)``, while the robot
  reports ``G_meas = FK_nominal(q + e)``;
- ``"none"``: exact poses.

Camera noise (on the target2cam pose ``C`` the camera reports):

- ``"isotropic"``: ``w`` and ``v`` Gaussian with one standard deviation per kind;
- ``"anisotropic"``: ``(w, v)`` Gaussian with a full 6x6 covariance, constant in the camera
  frame (:func:`camera_covariance` builds a PnP-like one);
- ``"pnp"``: the chessboard's corners are projected with the true pose and a small radial
  distortion, shifted by a corner-detector bias, perturbed by pixel noise, and the pose is
  re-estimated with ``cv2.solvePnP`` assuming no distortion (:func:`simulate_pnp`);
- ``"none"``: exact poses.

Tangent convention of the covariances
-------------------------------------
A camera error ``(w, v)`` (order: rotation first) perturbs ``C = [R | t]`` as
``R' = exp(hat(w)) R`` and ``t' = t + v``: both in the camera frame, ``w`` in radians and
``v`` in the scene's length unit.  This is the convention of :mod:`~axxb_cv.synthetic.scenes`,
and of the ``cov_target2cam`` field of the scenes built here.  A robot error ``xi = (w, v)``
perturbs ``G`` on the right, ``G' = G se3_exp(xi)`` (a twist in the flange frame, same units);
``cov_gripper2base`` is the covariance of ``xi``.

Heavy tails
-----------
``tails=dof`` replaces a Gaussian draw ``L z`` by the multivariate Student-t draw
``L z sqrt((dof - 2) / g)`` with ``g`` chi-square with ``dof`` degrees of freedom, one ``g``
per pose (per image for the PnP pixel noise): its covariance is the Gaussian's when
``dof > 2``.  For ``dof <= 2`` the covariance does not exist and the draw is
``L z sqrt(dof / g)`` (``L L^T`` is then the scale matrix).  The Gaussian ``z`` are drawn
first, so a heavy-tailed scene is its Gaussian twin with a random factor per pose.

Lengths are in metres at ``scale=1``; every length, standard deviation and covariance given
to :func:`rig_scene` is in the scene's unit (after ``scale``).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .. import geometry as geo
from ..errors import InvalidInputError
from .._optional_dependencies import require_extra
from .scenes import _check_n, _check_setup, _scaled, scene_of

__all__ = [
    "DHParameters",
    "UR5_DH",
    "forward_kinematics",
    "body_jacobian",
    "perturb_dh",
    "kinematic_absorption",
    "dh_error_modes",
    "PnPCamera",
    "camera_covariance",
    "simulate_pnp",
    "rig_scene",
    "random_rig_scene",
    "ROBOT_NOISE_MODELS",
    "CAMERA_NOISE_MODELS",
]

ROBOT_NOISE_MODELS = ("none", "twist", "joints", "kinematic")
CAMERA_NOISE_MODELS = ("none", "isotropic", "anisotropic", "pnp")


# --------------------------------------------------------------------------- kinematics

def _as_vector(name, value, length=None):
    v = np.array(value, dtype=float).reshape(-1)
    if length is not None and v.shape != (length,):
        raise InvalidInputError(f"{name} must have {length} entries, got shape {np.shape(value)}")
    if not np.all(np.isfinite(v)):
        raise InvalidInputError(f"{name} must be finite, got {value!r}")
    v.setflags(write=False)
    return v


@dataclass(frozen=True, eq=False)
class DHParameters:
    """Standard (distal) Denavit-Hartenberg parameters of a serial arm of revolute joints.

    Joint ``i`` contributes ``Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i)`` with
    ``theta_i = q_i + theta_offset_i``; the product over the joints maps the flange frame
    to the base frame.

    Attributes
    ----------
    d : ndarray, shape (k,)
        Offsets along the previous joint's z axis (length unit, metres for :data:`UR5_DH`).
    a : ndarray, shape (k,)
        Link lengths along the new x axis (length unit).
    alpha : ndarray, shape (k,)
        Link twists about the new x axis (radians).
    theta_offset : ndarray, shape (k,), optional
        Joint zero offsets added to the joint angles (radians); zeros by default.
    """

    d: np.ndarray
    a: np.ndarray
    alpha: np.ndarray
    theta_offset: np.ndarray = field(default=None)

    def __post_init__(self):
        d = _as_vector("d", self.d)
        k = d.shape[0]
        if k == 0:
            raise InvalidInputError("DHParameters needs at least one joint")
        object.__setattr__(self, "d", d)
        object.__setattr__(self, "a", _as_vector("a", self.a, k))
        object.__setattr__(self, "alpha", _as_vector("alpha", self.alpha, k))
        offset = np.zeros(k) if self.theta_offset is None else self.theta_offset
        object.__setattr__(self, "theta_offset", _as_vector("theta_offset", offset, k))

    @property
    def n_joints(self) -> int:
        """Number of joints ``k``."""
        return int(self.d.shape[0])


#: The published standard DH parameters of the Universal Robots UR5 (metres, radians).
UR5_DH = DHParameters(
    d=(0.089159, 0.0, 0.0, 0.10915, 0.09465, 0.0823),
    a=(0.0, -0.425, -0.39225, 0.0, 0.0, 0.0),
    alpha=(np.pi / 2, 0.0, 0.0, np.pi / 2, -np.pi / 2, 0.0),
)


def _joint_angles(q, dh):
    q = np.asarray(q, dtype=float)
    single = q.ndim == 1
    q = np.atleast_2d(q)
    if q.ndim != 2 or q.shape[1] != dh.n_joints:
        raise InvalidInputError(
            f"q must have shape (n, {dh.n_joints}) or ({dh.n_joints},), got {np.shape(q)}")
    if not np.all(np.isfinite(q)):
        raise InvalidInputError("q must be finite")
    return q, single


def _link_transforms(q, dh):
    """The per-joint transforms ``A_i(q_i)``, shape (n, k, 4, 4)."""
    theta = q + dh.theta_offset
    ct, st = np.cos(theta), np.sin(theta)
    ca, sa = np.cos(dh.alpha), np.sin(dh.alpha)
    A = np.zeros(q.shape + (4, 4))
    A[..., 0, 0] = ct
    A[..., 0, 1] = -st * ca
    A[..., 0, 2] = st * sa
    A[..., 0, 3] = dh.a * ct
    A[..., 1, 0] = st
    A[..., 1, 1] = ct * ca
    A[..., 1, 2] = -ct * sa
    A[..., 1, 3] = dh.a * st
    A[..., 2, 1] = sa
    A[..., 2, 2] = ca
    A[..., 2, 3] = dh.d
    A[..., 3, 3] = 1.0
    return A


def _cumulative_frames(q, dh):
    """Frames ``T_0 = I, T_1 = A_1, ..., T_k = A_1 ... A_k``, shape (n, k + 1, 4, 4)."""
    A = _link_transforms(q, dh)
    frames = np.empty((q.shape[0], dh.n_joints + 1, 4, 4))
    frames[:, 0] = np.eye(4)
    # A loop over the joints (six products of (n, 4, 4) batches), not over the poses.
    for i in range(dh.n_joints):
        frames[:, i + 1] = frames[:, i] @ A[:, i]
    return frames


def forward_kinematics(q, dh=UR5_DH):
    """Flange poses of a serial arm for a batch of joint configurations.

    Parameters
    ----------
    q : array_like, shape (n, k) or (k,)
        Joint angles in radians (``k = dh.n_joints``, 6 for :data:`UR5_DH`).
    dh : DHParameters, default UR5_DH
        The arm's kinematic model.

    Returns
    -------
    ndarray, shape (n, 4, 4) or (4, 4)
        flange2base (gripper2base) transforms, in the length unit of ``dh``.
    """
    q, single = _joint_angles(q, dh)
    T = _cumulative_frames(q, dh)[:, -1]
    return T[0] if single else T


def body_jacobian(q, dh=UR5_DH):
    """Jacobians of the flange pose in the flange frame, for a batch of configurations.

    Parameters
    ----------
    q : array_like, shape (n, k) or (k,)
        Joint angles in radians.
    dh : DHParameters, default UR5_DH

    Returns
    -------
    ndarray, shape (n, 6, k) or (6, k)
        ``J`` with ``FK(q + dq) ~= FK(q) se3_exp(J dq)`` to first order: column ``i`` is
        the twist ``(w, v)`` (radians, length unit) of joint ``i`` in the flange frame.

    Notes
    -----
    Joint ``i`` turns about the z axis ``z_i`` of frame ``T_i = A_1 ... A_i`` through its
    origin ``p_i``; its twist in the base frame is ``(z_i, p_i x z_i)``, and the adjoint of
    ``FK(q)^-1`` carries it to the flange frame.
    """
    q, single = _joint_angles(q, dh)
    frames = _cumulative_frames(q, dh)
    z = frames[:, :-1, :3, 2]
    p = frames[:, :-1, :3, 3]
    spatial = np.concatenate([z, np.cross(p, z)], axis=-1)          # (n, k, 6)
    Ad_inv = geo.se3_adjoint(geo.se3_inverse(frames[:, -1]))         # (n, 6, 6)
    J = Ad_inv @ np.swapaxes(spatial, 1, 2)
    return J[0] if single else J


def perturb_dh(dh=UR5_DH, *, length_sigma=5e-4, angle_sigma=np.deg2rad(0.05),
               joint_offset_sigma=np.deg2rad(0.05), random_state=None):
    """A seeded "real" arm: the nominal DH parameters plus small Gaussian errors.

    Parameters
    ----------
    dh : DHParameters, default UR5_DH
        The nominal model.
    length_sigma : float, default 5e-4
        Standard deviation of the errors on every ``d`` and ``a`` (length unit of ``dh``;
        0.5 mm for a model in metres).
    angle_sigma : float, default 0.05 degrees in radians
        Standard deviation of the errors on every ``alpha`` (radians).
    joint_offset_sigma : float, default 0.05 degrees in radians
        Standard deviation of the joint zero offsets added to ``theta_offset`` (radians).
    random_state : None, int or numpy.random.Generator

    Returns
    -------
    DHParameters
        Its forward kinematics differs from the nominal one by a smooth function of the
        joint angles.
    """
    sig = [_nonneg(name, s) for name, s in (("length_sigma", length_sigma),
                                            ("angle_sigma", angle_sigma),
                                            ("joint_offset_sigma", joint_offset_sigma))]
    rng = np.random.default_rng(random_state)
    z = rng.standard_normal((4, dh.n_joints))
    return DHParameters(
        d=dh.d + sig[0] * z[0],
        a=dh.a + sig[0] * z[1],
        alpha=dh.alpha + sig[1] * z[2],
        theta_offset=dh.theta_offset + sig[2] * z[3],
    )


def kinematic_absorption(real, nominal=UR5_DH):
    """The parts of a kinematic model's error that are constant transforms at its two ends.

    With ``A_i = Rz(q_i + theta_offset_i) Tz(d_i) Tx(a_i) Rx(alpha_i)``, the first joint's
    ``Rz`` and ``Tz`` commute, so errors of ``theta_offset_1`` and ``d_1`` are a constant
    transform ``E`` before the whole chain; after the last joint's rotation everything is
    constant, so the errors of ``theta_offset_k``, ``d_k``, ``a_k`` and ``alpha_k`` are a
    constant transform ``K`` after it:

        ``FK_real(q) = E FK_hybrid(q) K``   for every ``q``,

    where ``FK_hybrid`` is the real arm with the nominal values of those six parameters.
    A calibration from the nominal model's poses sees ``E`` and ``K`` as parts of the fixed
    transforms: eye-in-hand (``G X C = Y``) it determines ``X' = K X`` and ``Y' = E^-1 Y``;
    eye-to-hand (``G Y = X C``) ``X' = E^-1 X`` and ``Y' = K Y``.  Only the rest of the model
    error (``FK_hybrid`` against the nominal model) varies with the configuration.

    Parameters
    ----------
    real, nominal : DHParameters
        The same number of joints and length unit.

    Returns
    -------
    E, K : ndarray, shape (4, 4)
    hybrid : DHParameters
    """
    if real.n_joints != nominal.n_joints:
        raise InvalidInputError(
            f"real and nominal arms have {real.n_joints} and {nominal.n_joints} joints")
    k = real.n_joints
    E = np.eye(4)
    turn = real.theta_offset[0] - nominal.theta_offset[0]
    E[:2, :2] = [[np.cos(turn), -np.sin(turn)], [np.sin(turn), np.cos(turn)]]
    E[2, 3] = real.d[0] - nominal.d[0]

    def last_link(dh, angle):
        # the last link's transform at joint angle `angle` (k joints, all others unused)
        q = np.zeros((1, k))
        q[0, -1] = angle
        return _link_transforms(q, dh)[0, -1]

    # K = [Tz Tx Rx]_nominal^-1 Rz(offset_real - offset_nominal) [Tz Tx Rx]_real
    K = geo.se3_inverse(last_link(nominal, -nominal.theta_offset[-1])) @ \
        last_link(real, -nominal.theta_offset[-1])
    ends = np.zeros(k, dtype=bool)
    ends[[0, -1]] = True
    last = np.zeros(k, dtype=bool)
    last[-1] = True
    hybrid = DHParameters(
        d=np.where(ends, nominal.d, real.d),
        a=np.where(last, nominal.a, real.a),
        alpha=np.where(last, nominal.alpha, real.alpha),
        theta_offset=np.where(ends, nominal.theta_offset, real.theta_offset),
    )
    return E, K, hybrid


def dh_error_modes(q, dh=UR5_DH, *, length_sigma=5e-4, angle_sigma=np.deg2rad(0.05),
                   joint_offset_sigma=np.deg2rad(0.05)):
    """How an uncertain DH model moves the flange poses: ``robot_error_modes`` for maximum
    likelihood.

    Parameters
    ----------
    q : array_like, shape (n, k)
        The stations' joint angles (radians).
    dh : DHParameters, default UR5_DH
        The model the robot reports its poses with.
    length_sigma, angle_sigma, joint_offset_sigma : float
        Standard deviations of the model's errors on every ``d`` and ``a`` (its length
        unit), every ``alpha`` and every joint zero offset (radians): what
        :func:`perturb_dh` draws.

    Returns
    -------
    ndarray, shape (n, 6, 4 k)
        Column ``j`` of pose ``i``: the flange-frame twist ``[omega, v]`` of ``FK(q_i)`` that
        one standard deviation of parameter ``j`` (``d``, then ``a``, ``alpha``,
        ``theta_offset``, joint by joint) causes, ``log(FK(q_i)^-1 FK'(q_i))`` to first order
        (central differences).
    """
    q, _ = _joint_angles(q, dh)
    k = dh.n_joints
    sig = [_nonneg(name, v) for name, v in (("length_sigma", length_sigma),
                                            ("angle_sigma", angle_sigma),
                                            ("joint_offset_sigma", joint_offset_sigma))]
    sigmas = np.repeat([sig[0], sig[0], sig[1], sig[2]], k)
    base = np.stack([dh.d, dh.a, dh.alpha, dh.theta_offset])          # (4, k)
    F_inv = geo.se3_inverse(forward_kinematics(q, dh))
    modes = np.zeros((q.shape[0], 6, 4 * k))
    # Central differences with steps of 1e-6 of the arm's size (lengths) or of a radian:
    # their truncation error (~h^2) and rounding error (~eps / h) are both ~1e-12 relative.
    length_step = 1e-6 * max(1.0, float(np.abs(base[:2]).max()))
    for j in np.flatnonzero(sigmas > 0):     # one batched FK per parameter, over every pose
        h = length_step if j < 2 * k else 1e-6
        twists = []
        for step in (h, -h):
            p = base.copy()
            p.flat[j] += step
            moved = DHParameters(d=p[0], a=p[1], alpha=p[2], theta_offset=p[3])
            twists.append(geo.se3_log(F_inv @ forward_kinematics(q, moved)))
        modes[:, :, j] = (twists[0] - twists[1]) / (2.0 * h) * sigmas[j]
    return modes


def _identifiable(setup, X, Y, real):
    """The X and Y the nominal model's poses determine (:func:`kinematic_absorption`)."""
    if real is UR5_DH:
        return X, Y
    E, K, _ = kinematic_absorption(real, UR5_DH)
    if setup == "eye_in_hand":
        return K @ X, geo.se3_inverse(E) @ Y
    return geo.se3_inverse(E) @ X, K @ Y


# --------------------------------------------------------------------------- noise draws

def _nonneg(name, value):
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise InvalidInputError(f"{name} must be a number >= 0, got {value!r}") from None
    if not np.isfinite(value) or value < 0:
        raise InvalidInputError(f"{name} must be a finite number >= 0, got {value!r}")
    return value


def _check_dof(name, dof):
    if dof is None:
        return None
    value = _nonneg(name, dof)
    if value == 0:
        raise InvalidInputError(f"{name} must be None or a number of degrees of freedom > 0")
    return value


def _sqrt_psd(cov):
    """``L`` with ``L L^T = cov`` for symmetric positive semi-definite matrices (..., d, d).

    The symmetric square root (eigen-decomposition) accepts singular covariances, which
    a Cholesky factorisation would reject (a joint-noise covariance at a singular arm).
    """
    lam, V = np.linalg.eigh(cov)
    return V * np.sqrt(np.clip(lam, 0.0, None))[..., None, :]


def _draw(rng, L, n, dof):
    """n zero-mean draws with covariance ``L L^T``; L is (d, d) or (n, d, d).

    Student-t with ``dof`` degrees of freedom when ``dof`` is given (one chi-square per
    draw), scaled to the same covariance when ``dof > 2``.
    """
    d = L.shape[-1]
    z = rng.standard_normal((n, d))
    e = np.einsum("...ij,...j->...i", L, z)
    if dof is not None:
        e = e * _t_factors(rng, n, dof)[:, None]
    return e


def _t_factors(rng, n, dof):
    """Per-draw factors turning standard Gaussian draws into Student-t ones (see module doc)."""
    g = rng.chisquare(dof, size=n)
    numerator = dof - 2.0 if dof > 2 else dof
    return np.sqrt(numerator / g)


def _check_covariance(name, cov, scale):
    """A (6, 6) covariance in scene units -> the same one in metres."""
    C = np.array(cov, dtype=float)
    if C.shape != (6, 6) or not np.all(np.isfinite(C)):
        raise InvalidInputError(f"{name} as a covariance must be a finite (6, 6) array, "
                                f"got shape {np.shape(cov)}")
    if not np.allclose(C, C.T, rtol=1e-10, atol=1e-14 * max(1.0, np.abs(C).max())):
        raise InvalidInputError(f"{name} must be a symmetric (6, 6) covariance")
    C = 0.5 * (C + C.T)
    if np.linalg.eigvalsh(C)[0] < -1e-12 * max(np.abs(C).max(), 1e-300):
        raise InvalidInputError(f"{name} must be positive semi-definite")
    D = np.diag([1.0, 1.0, 1.0, 1.0 / scale, 1.0 / scale, 1.0 / scale])
    return D @ C @ D


def _rescale_cov(cov, scale):
    """Covariances in metres (..., 6, 6) -> in the scene's unit."""
    if cov is None:
        return None
    D = np.array([1.0, 1.0, 1.0, scale, scale, scale])
    return cov * D[:, None] * D[None, :]


def camera_covariance(rotation_sigma=np.deg2rad(0.05), translation_sigma=5e-5, *,
                      depth_ratio=4.0, in_plane_ratio=0.3, correlation=0.5):
    """A PnP-like 6x6 covariance of a target2cam pose, constant in the camera frame.

    The camera looks along its z axis.  A planar target's tilt (rotation about the camera's
    x and y axes) and its distance are the poorly observed directions of a pose estimated
    from its image, and a tilt about x is partly confused with a translation along y (both
    move the image of the board's near edge): this is the shape of the covariance a PnP
    solver's Jacobian gives for a board seen roughly face-on, near the optical axis, with
    the target's origin at the board's centre.

    Parameters
    ----------
    rotation_sigma : float, default 0.05 degrees in radians
        Standard deviation of the tilt errors ``w_x`` and ``w_y`` (radians).
    translation_sigma : float, default 5e-5
        Standard deviation of the lateral translation errors ``v_x`` and ``v_y`` (length
        unit; 0.05 mm in metres).
    depth_ratio : float, default 4.0
        Standard deviation of the depth error ``v_z`` over the lateral one.
    in_plane_ratio : float, default 0.3
        Standard deviation of the rotation about the optical axis ``w_z`` over the tilt one.
    correlation : float, default 0.5
        Correlation of ``w_x`` with ``v_y``; ``w_y`` and ``v_x`` get its opposite (the
        image shift of a tilt about y has the sign opposite to that of a tilt about x).
        ``|correlation| < 1``.

    Returns
    -------
    ndarray, shape (6, 6)
        The covariance of ``(w, v)`` in the tangent convention of the module (camera frame,
        ``R' = exp(hat(w)) R``, ``t' = t + v``): radians and the length unit.
    """
    rs = _nonneg("rotation_sigma", rotation_sigma)
    ts = _nonneg("translation_sigma", translation_sigma)
    ratios = [_nonneg(n, v) for n, v in (("depth_ratio", depth_ratio),
                                         ("in_plane_ratio", in_plane_ratio))]
    rho = float(correlation)
    if not abs(rho) < 1:
        raise InvalidInputError(f"correlation must lie in (-1, 1), got {correlation!r}")
    std = np.array([rs, rs, rs * ratios[1], ts, ts, ts * ratios[0]])
    corr = np.eye(6)
    corr[0, 4] = corr[4, 0] = rho       # w_x with v_y
    corr[1, 3] = corr[3, 1] = -rho      # w_y with v_x
    return corr * std[:, None] * std[None, :]


# --------------------------------------------------------------------------- camera and PnP

@dataclass(frozen=True)
class PnPCamera:
    """A pinhole camera, the chessboard it sees, and the systematic errors of a PnP pipeline.

    The target frame is OpenCV's chessboard frame: origin at the first inner corner, x along
    the rows of ``board_corners[0]`` corners, y along the columns, z into the board (a board
    seen face-on has ``R_target2cam = I``).

    Attributes
    ----------
    width, height : int
        Image size in pixels (1280 x 800).
    fx, fy, cx, cy : float
        Intrinsics in pixels.
    k1 : float
        Radial distortion of the lens, ``x_d = x (1 + k1 r^2)`` in normalised coordinates,
        used to project the corners but unknown to the solver (which assumes none): the
        residual of an imperfect intrinsic calibration.
    corner_bias_px : float
        Shift of every detected corner towards the image of the board's centre, in pixels
        (a corner detector's pull on blurred, foreshortened squares).  It scales the board's
        image down by a view-dependent amount.
    board_corners : tuple of int
        Inner corners along the target's x and y axes (9 x 6).
    square_size : float
        Side of a square in metres (25 mm); multiplied by ``scale`` in a scene.
    margin_px : float
        Stations whose corners come closer than this to the image border are re-drawn.
    max_view_angle_deg : float
        Stations where the angle between the board's normal and the line of sight exceeds
        this are re-drawn (a board seen nearly edge-on).
    """

    width: int = 1280
    height: int = 800
    fx: float = 1000.0
    fy: float = 1000.0
    cx: float = 639.5
    cy: float = 399.5
    k1: float = 0.005
    corner_bias_px: float = 0.05
    board_corners: tuple = (9, 6)
    square_size: float = 0.025
    margin_px: float = 20.0
    max_view_angle_deg: float = 60.0

    @property
    def camera_matrix(self) -> np.ndarray:
        """The 3x3 intrinsic matrix ``K`` (pixels)."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def object_points(self, scale=1.0) -> np.ndarray:
        """Board corners in the target frame, shape (N, 3), row-major along x (scene unit)."""
        nx, ny = self.board_corners
        gx, gy = np.meshgrid(np.arange(nx), np.arange(ny))
        s = self.square_size * scale
        return np.column_stack([gx.ravel() * s, gy.ravel() * s, np.zeros(nx * ny)])

    def board_centre(self, scale=1.0) -> np.ndarray:
        """The centre of the corner grid in the target frame, shape (3,) (scene unit)."""
        nx, ny = self.board_corners
        s = self.square_size * scale
        return np.array([0.5 * (nx - 1) * s, 0.5 * (ny - 1) * s, 0.0])


def _check_camera(camera):
    if camera is None:
        return PnPCamera()
    if not isinstance(camera, PnPCamera):
        raise InvalidInputError(f"camera must be a PnPCamera, got {type(camera).__name__}")
    values = (camera.width, camera.height, camera.fx, camera.fy, camera.square_size)
    if not all(np.isfinite(v) and v > 0 for v in values):
        raise InvalidInputError("camera width, height, fx, fy and square_size must be > 0")
    values = (camera.cx, camera.cy, camera.k1, camera.corner_bias_px, camera.margin_px)
    if not all(np.isfinite(v) for v in values) or not 0 < camera.max_view_angle_deg < 90:
        raise InvalidInputError("camera cx, cy, k1, corner_bias_px and margin_px must be finite "
                                "and max_view_angle_deg in (0, 90)")
    nx, ny = camera.board_corners
    if nx < 2 or ny < 2:
        raise InvalidInputError(
            f"board_corners must be at least (2, 2), got {camera.board_corners}")
    return camera


def _project(camera, C, P, k1=0.0):
    """Pixels (n, N, 2) and depths (n, N) of points P (N, 3) seen from poses C (n, 4, 4)."""
    Pc = np.einsum("nij,kj->nki", C[:, :3, :3], P) + C[:, None, :3, 3]
    z = Pc[..., 2]
    xy = Pc[..., :2] / z[..., None]
    if k1:
        xy = xy * (1.0 + k1 * np.sum(xy * xy, axis=-1, keepdims=True))
    uv = xy * np.array([camera.fx, camera.fy]) + np.array([camera.cx, camera.cy])
    return uv, z


def _pnp_jacobian_covariance(cv2, camera, C, P, pixel_sigma):
    """``sigma^2 (J^T J)^-1`` per pose, with J the pixels' Jacobian wrt ``(w, v)``.

    cv2.projectPoints differentiates with respect to the Rodrigues vector ``r`` of R; a
    perturbation ``exp(hat(w)) R`` changes ``r`` by ``J_l(r)^-1 w`` to first order, with
    the left Jacobian ``J_l(r) = J_r(-r)``, so the rotation columns are right-multiplied
    by ``J_r(-r)^-1``.  The translation columns are already those of ``t' = t + v``.
    """
    K = camera.camera_matrix
    rvecs = geo.so3_log(C[:, :3, :3])
    J = np.empty((C.shape[0], 2 * P.shape[0], 6))
    for i in range(C.shape[0]):
        _, jac = cv2.projectPoints(P, rvecs[i], C[i, :3, 3], K, None)
        J[i] = jac[:, :6]
    J[:, :, :3] = J[:, :, :3] @ geo.so3_right_jacobian_inverse(-rvecs)
    info = np.swapaxes(J, 1, 2) @ J
    cov = pixel_sigma ** 2 * np.linalg.inv(info)
    return 0.5 * (cov + np.swapaxes(cov, 1, 2))


def simulate_pnp(T_target2cam, *, camera=None, pixel_sigma=0.3, tails=None, scale=1.0,
                 random_state=None):
    """Target2cam poses as a PnP pipeline measures them from images of a chessboard.

    For each true pose the board's corners are projected with the lens distortion
    ``camera.k1``, moved by ``camera.corner_bias_px`` towards the image of the board's
    centre, perturbed by Gaussian (or Student-t) pixel noise, and the pose is solved again
    with ``cv2.solvePnP`` (``SOLVEPNP_IPPE``, then ``cv2.solvePnPRefineLM``) assuming no
    distortion.  The errors are therefore pose dependent, larger along the optical axis
    than across it, and biased by the systematic part.

    Parameters
    ----------
    T_target2cam : array_like, shape (n, 4, 4)
        True target2cam poses (OpenCV's chessboard frame, see :class:`PnPCamera`), lengths
        in metres times `scale`.
    camera : PnPCamera, optional
        Intrinsics, board and systematic errors; ``PnPCamera()`` by default.  Set ``k1=0``
        and ``corner_bias_px=0`` for white noise only.
    pixel_sigma : float, default 0.3
        Standard deviation of the pixel noise per image coordinate (pixels).
    tails : None or float
        Degrees of freedom of a Student-t pixel noise (one chi-square draw per image,
        so some images are noisier than others), with the same covariance when > 2.
    scale : float, default 1.0
        Length unit of the poses: the board's squares measure ``camera.square_size *
        scale``.
    random_state : None, int or numpy.random.Generator

    Returns
    -------
    T_measured : ndarray, shape (n, 4, 4)
        The poses PnP returns.
    cov : ndarray, shape (n, 6, 6)
        ``pixel_sigma^2 (J^T J)^-1`` at the true poses, with ``J`` the Jacobian of the
        undistorted projection (``cv2.projectPoints``) with respect to ``(w, v)``: the
        covariance of the white part of the error, in the module's tangent convention
        (camera frame, ``R' = exp(hat(w)) R``, ``t' = t + v``, rotation first; radians and
        the length unit of the poses).  It does not include the systematic part.

    Raises
    ------
    InvalidInputError
        When OpenCV (the ``opencv`` extra) is not installed, when the board is behind the
        camera, or on invalid arguments.  Corners outside the image are not checked here
        (:func:`rig_scene` draws its stations so that they never are).
    """
    require_extra("opencv", "simulate_pnp (camera_noise='pnp')")
    import cv2

    camera = _check_camera(camera)
    sigma = _nonneg("pixel_sigma", pixel_sigma)
    dof = _check_dof("tails", tails)
    scale = _check_scale(scale)
    C = np.array(T_target2cam, dtype=float)
    if C.ndim != 3 or C.shape[1:] != (4, 4) or not np.all(np.isfinite(C)):
        raise InvalidInputError(f"T_target2cam must be a finite (n, 4, 4) array, got {np.shape(C)}")
    rng = np.random.default_rng(random_state)
    C = _scaled(C, 1.0 / scale)
    P = camera.object_points()
    uv, z = _project(camera, C, P, camera.k1)
    if np.any(z <= 0):
        raise InvalidInputError("the board must be in front of the camera at every pose")

    # The systematic part: a pull towards the image of the board's centre.
    centre, _ = _project(camera, C, camera.board_centre()[None, :], camera.k1)
    towards = centre - uv
    towards /= np.maximum(np.linalg.norm(towards, axis=-1, keepdims=True), 1e-12)
    uv = uv + camera.corner_bias_px * towards

    # Pixel noise, drawn after everything else.
    n, N = uv.shape[:2]
    noise = sigma * rng.standard_normal((n, N, 2))
    if dof is not None:
        noise = noise * _t_factors(rng, n, dof)[:, None, None]
    uv = uv + noise

    K = camera.camera_matrix
    measured = np.empty_like(C)
    for i in range(n):
        rvec, tvec = _solve_pnp(cv2, P, uv[i], K)
        measured[i] = geo.make_transform(geo.so3_exp(rvec), tvec)
    cov = _pnp_jacobian_covariance(cv2, camera, C, P, sigma)
    return _scaled(measured, scale), _rescale_cov(cov, scale)


def _solve_pnp(cv2, P, uv, K):
    """One planar PnP: IPPE's best solution refined by Levenberg-Marquardt.

    IPPE is the closed-form solver for planar targets (it never needs an initial guess);
    the refinement minimises the reprojection error like ``SOLVEPNP_ITERATIVE`` would.
    """
    img = np.ascontiguousarray(uv.reshape(-1, 1, 2))
    obj = np.ascontiguousarray(P.reshape(-1, 1, 3))
    ok, rvec, tvec = cv2.solvePnP(obj, img, K, None, flags=cv2.SOLVEPNP_IPPE)
    if not ok:
        ok, rvec, tvec = cv2.solvePnP(obj, img, K, None, flags=cv2.SOLVEPNP_ITERATIVE)
        if not ok:  # pragma: no cover - stations are drawn so that the board is well seen
            raise InvalidInputError("cv2.solvePnP failed on a simulated image")
    rvec, tvec = cv2.solvePnPRefineLM(obj, img, K, None, rvec, tvec)
    return rvec.reshape(3), tvec.reshape(3)


# --------------------------------------------------------------------------- stations

# Nominal joint angles (degrees) where the camera sees the target.  Eye-in-hand: tool
# pointing down, flange ~0.6 m above the table (the base's mounting plane, z = 0) and
# ~0.45 m in front of the base.  Eye-to-hand: tool horizontal at ~0.42 m height, pointing
# away from the base along -x, towards a camera in front of the robot.
_Q0_DEG = {
    "eye_in_hand": np.array([0.0, -90.0, 65.0, -65.0, -90.0, 0.0]),
    "eye_to_hand": np.array([0.0, -90.0, 90.0, 0.0, 90.0, 0.0]),
}
# Half-ranges (degrees, at spread=1) of the joint motions drawn around the nominal
# configuration.  The wrist joints then re-aim the view (below), and the last joint turns
# the camera (or the board) about its axis.
_Q_RANGE_DEG = {
    "eye_in_hand": np.array([40.0, 20.0, 25.0, 25.0, 25.0, 60.0]),
    "eye_to_hand": np.array([25.0, 15.0, 20.0, 35.0, 35.0, 60.0]),
}
# The joints that re-aim each station so the board's centre lands near the image centre:
# the wrist for a camera on the flange, the base and shoulder for a board on the flange
# (whose image position depends on where the flange is, not on how it is turned).
_AIM_JOINTS = {"eye_in_hand": (3, 4), "eye_to_hand": (0, 1)}
# Distance from the camera to the board's centre, metres.
_DISTANCE = {"eye_in_hand": (0.3, 0.8), "eye_to_hand": (0.6, 1.4)}
# Where the board's centre is aimed, in normalised image coordinates (half-ranges x, y).
_AIM_HALF_RANGE = np.array([0.15, 0.1])
_MAX_DRAW_ROUNDS = 200


def _look_at(z_axis, up_hint):
    """A rotation (columns = camera axes in the world) looking along z_axis, y near -up_hint."""
    z = z_axis / np.linalg.norm(z_axis)
    y = -up_hint - np.dot(-up_hint, z) * z
    y /= np.linalg.norm(y)
    return np.column_stack([np.cross(y, z), y, z])


def _fixed_transforms(rng, setup, camera):
    """X, Y (metres) and the nominal joint angles (radians) of a rig."""
    q0 = np.deg2rad(_Q0_DEG[setup] + rng.uniform(-5.0, 5.0, 6))
    G0 = forward_kinematics(q0)
    c_board = camera.board_centre()
    if setup == "eye_in_hand":
        # Camera on the flange: looking along the flange's z axis, tilted by a few degrees,
        # 3-8 cm off the flange's axis and 2-6 cm in front of it, turned about it at random.
        tilt_axis = rng.uniform(0, 2 * np.pi)
        tilt_angle = np.deg2rad(rng.uniform(2.0, 10.0))
        R_X = geo.so3_exp(np.array([0.0, 0.0, rng.uniform(-np.pi, np.pi)])) @ geo.so3_exp(
            tilt_angle * np.array([np.cos(tilt_axis), np.sin(tilt_axis), 0.0]))
        radial, axial = rng.uniform(0.03, 0.08), rng.uniform(0.02, 0.06)
        phase = rng.uniform(0, 2 * np.pi)
        X = geo.make_transform(R_X, [radial * np.cos(phase), radial * np.sin(phase), axial])
        # Target flat on the table (z = 0), where the nominal optical axis meets it; its z
        # axis points down, into the table, and it is turned about the vertical at random.
        cam0 = G0 @ X
        origin, axis = cam0[:3, 3], cam0[:3, 2]
        centre = origin + (-origin[2] / axis[2]) * axis
        yaw = rng.uniform(-np.pi, np.pi)
        x_b = np.array([np.cos(yaw), np.sin(yaw), 0.0])
        z_b = np.array([0.0, 0.0, -1.0])
        R_Y = np.column_stack([x_b, np.cross(z_b, x_b), z_b])
        Y = geo.make_transform(R_Y, centre - R_Y @ c_board)
    else:
        # Board on the flange, facing out along the flange's z axis (its own z points back
        # into the tool), 1-4 cm in front of the flange, turned about the axis at random.
        yaw = rng.uniform(-np.pi, np.pi)
        x_b = np.array([np.cos(yaw), np.sin(yaw), 0.0])
        z_b = np.array([0.0, 0.0, -1.0])
        R_Y = np.column_stack([x_b, np.cross(z_b, x_b), z_b])
        Y = geo.make_transform(R_Y, np.array([0.0, 0.0, rng.uniform(0.01, 0.04)]) - R_Y @ c_board)
        # Camera in front of the robot, 0.8-1.1 m from the nominal board, above it by
        # 10-25 degrees and to the side by up to 15, looking at it upright, rolled a little.
        board0 = G0 @ Y
        centre = board0[:3, :3] @ c_board + board0[:3, 3]
        out = G0[:3, 2]
        side = np.cross(np.array([0.0, 0.0, 1.0]), out)
        side /= np.linalg.norm(side)
        up = np.cross(out, side)
        elev, azim = np.deg2rad(rng.uniform(10.0, 25.0)), np.deg2rad(rng.uniform(-15.0, 15.0))
        direction = (np.cos(elev) * (np.cos(azim) * out + np.sin(azim) * side) + np.sin(elev) * up)
        position = centre + rng.uniform(0.8, 1.1) * direction
        R_X = _look_at(-direction, np.array([0.0, 0.0, 1.0]))
        R_X = R_X @ geo.so3_exp(np.array([0.0, 0.0, np.deg2rad(rng.uniform(-15.0, 15.0))]))
        X = geo.make_transform(R_X, position)
    return X, Y, q0


def _camera_poses(setup, X, Y, G):
    """True target2cam from the closure: G X C = Y (eye-in-hand), G Y = X C (eye-to-hand)."""
    if setup == "eye_in_hand":
        return geo.se3_inverse(X) @ geo.se3_inverse(G) @ Y
    return geo.se3_inverse(X) @ G @ Y


def _aim(setup, X, Y, q, aim, c_board):
    """Re-aim the stations: Newton steps on two joints so the board centre projects at `aim`.

    Returns the corrected joint angles and whether each station converged.
    """
    joints = list(_AIM_JOINTS[setup])

    def residual(qq):
        C = _camera_poses(setup, X, Y, forward_kinematics(qq))
        p = C[:, :3, :3] @ c_board + C[:, :3, 3]
        return p[:, :2] / p[:, 2:3] - aim, p[:, 2]

    q = q.copy()
    h = 1e-6
    for _ in range(12):
        r, _ = residual(q)
        J = np.empty(r.shape + (2,))
        for k, j in enumerate(joints):
            dq = np.zeros(6)
            dq[j] = h
            J[:, :, k] = (residual(q + dq)[0] - residual(q - dq)[0]) / (2 * h)
        det = np.linalg.det(J)
        ok = np.abs(det) > 1e-6
        step = np.zeros_like(r)
        step[ok] = np.linalg.solve(J[ok], r[ok][..., None])[..., 0]
        # A bounded step keeps Newton from jumping to another branch of the arm.
        step = np.clip(step, -0.2, 0.2)
        q[:, joints] -= step
    r, depth = residual(q)
    converged = (np.max(np.abs(r), axis=1) < 1e-9) & (depth > 0)
    return q, converged


def _visible(camera, C, distance_range):
    """Whether the board is well seen from each pose C (n, 4, 4) (metres)."""
    P = camera.object_points()
    uv, z = _project(camera, C, P)
    m = camera.margin_px
    in_image = (np.all(z > 0, axis=1)
                & np.all((uv[..., 0] >= m) & (uv[..., 0] <= camera.width - 1 - m), axis=1)
                & np.all((uv[..., 1] >= m) & (uv[..., 1] <= camera.height - 1 - m), axis=1))
    centre = C[:, :3, :3] @ camera.board_centre() + C[:, :3, 3]
    dist = np.linalg.norm(centre, axis=1)
    # The board's normal towards the camera is -z_target; the line of sight from the board
    # to the camera is -centre: cos(view angle) = z_target . centre / |centre|.
    cos_view = np.einsum("ni,ni->n", C[:, :3, 2], centre) / dist
    facing = cos_view >= np.cos(np.deg2rad(camera.max_view_angle_deg))
    return in_image & facing & (dist >= distance_range[0]) & (dist <= distance_range[1])


def _stations(rng, setup, n, camera, spread):
    """X, Y (metres) and n joint configurations from which the board is well seen."""
    X, Y, q0 = _fixed_transforms(rng, setup, camera)
    half = np.deg2rad(_Q_RANGE_DEG[setup]) * spread
    q = np.empty((n, 6))
    todo = np.arange(n)
    for _ in range(_MAX_DRAW_ROUNDS):
        m = todo.size
        trial = q0 + rng.uniform(-1.0, 1.0, (m, 6)) * half
        aim = rng.uniform(-1.0, 1.0, (m, 2)) * _AIM_HALF_RANGE
        trial, ok = _aim(setup, X, Y, trial, aim, camera.board_centre())
        # Re-aiming must stay near the nominal configuration (no other branch of the arm).
        ok &= np.all(np.abs(trial - q0) <= 2.0 * np.maximum(half, np.deg2rad(10.0)), axis=1)
        C = _camera_poses(setup, X, Y, forward_kinematics(trial))
        ok &= _visible(camera, C, _DISTANCE[setup])
        q[todo[ok]] = trial[ok]
        todo = todo[~ok]
        if todo.size == 0:
            return X, Y, q
    raise InvalidInputError(
        f"could not draw {n} stations with the board in view for this camera "
        f"({todo.size} left): check its image size, focal lengths and board size")


# --------------------------------------------------------------------------- noise specs

# Defaults, at scale=1 (metres, radians).
_DEFAULT_TWIST = (np.deg2rad(0.01), 1e-4)          # per axis: rotation, translation
_DEFAULT_JOINT = np.deg2rad(0.01)                   # encoder noise per joint
_DEFAULT_KINEMATIC = (np.deg2rad(0.01), 5e-4, np.deg2rad(0.05))    # encoder, DH length, DH angle
_DEFAULT_ISOTROPIC = (np.deg2rad(0.03), 1e-4)       # per axis: rotation, translation
_DEFAULT_PIXEL = 0.3


def _check_scale(scale):
    try:
        scale = float(scale)
    except (TypeError, ValueError):
        raise InvalidInputError(f"scale must be a finite number > 0, got {scale!r}") from None
    if not np.isfinite(scale) or scale <= 0:
        raise InvalidInputError(f"scale must be a finite number > 0, got {scale!r}")
    return scale


def _pair(name, value, count):
    values = np.array(value, dtype=float).reshape(-1) if np.ndim(value) else None
    if values is None or values.shape != (count,):
        raise InvalidInputError(f"{name} must be a sequence of {count} numbers here, got {value!r}")
    return [_nonneg(name, v) for v in values]


def _robot_spec(model, sigma, scale):
    """Validated robot model and its parameters in metres."""
    if model not in ROBOT_NOISE_MODELS:
        raise InvalidInputError(
            f"robot_noise={model!r} is not valid; expected one of {ROBOT_NOISE_MODELS}")
    if model == "none":
        return model, None
    if model == "twist":
        if sigma is None:
            r, t = _DEFAULT_TWIST
            return model, np.diag([r * r] * 3 + [t * t] * 3)
        if np.shape(sigma) == (6, 6):
            return model, _check_covariance("robot_sigma", sigma, scale)
        r, t = _pair("robot_sigma", sigma, 2)
        t /= scale
        return model, np.diag([r * r] * 3 + [t * t] * 3)
    if model == "joints":
        s = _DEFAULT_JOINT if sigma is None else sigma
        s = np.array(s, dtype=float).reshape(-1)
        if s.shape not in ((1,), (6,)):
            raise InvalidInputError(
                f"robot_sigma for 'joints' must be one or 6 numbers, got {sigma!r}")
        s = np.array([_nonneg("robot_sigma", v) for v in np.broadcast_to(s, (6,))])
        return model, {"encoder": s}
    enc, length, angle = _DEFAULT_KINEMATIC if sigma is None else _pair("robot_sigma", sigma, 3)
    return model, {"encoder": np.full(6, enc), "length": length / scale, "angle": angle}


def _camera_spec(model, sigma, scale):
    """Validated camera model and its parameters in metres (covariance or pixel sigma)."""
    if model not in CAMERA_NOISE_MODELS:
        raise InvalidInputError(
            f"camera_noise={model!r} is not valid; expected one of {CAMERA_NOISE_MODELS}")
    if model == "none":
        return model, None
    if model == "pnp":
        return model, _nonneg("camera_sigma", _DEFAULT_PIXEL if sigma is None else sigma)
    if sigma is not None and np.shape(sigma) == (6, 6):
        return model, _check_covariance("camera_sigma", sigma, scale)
    if model == "isotropic":
        r, t = _DEFAULT_ISOTROPIC if sigma is None else _pair("camera_sigma", sigma, 2)
        if sigma is not None:
            t /= scale
        return model, np.diag([r * r] * 3 + [t * t] * 3)
    if sigma is None:
        return model, camera_covariance()
    r, t = _pair("camera_sigma", sigma, 2)
    return model, camera_covariance(r, t / scale)


def _tails_spec(tails):
    """(camera dof, robot dof) from None, a number or a pair."""
    if tails is None or np.ndim(tails) == 0:
        dof = _check_dof("tails", tails)
        return dof, dof
    if len(tails) != 2:
        raise InvalidInputError(
            f"tails must be None, a number or a (camera, robot) pair, got {tails!r}")
    return _check_dof("tails", tails[0]), _check_dof("tails", tails[1])


def _robot_measurements(rng, model, param, q, dof):
    """True and reported gripper2base (metres), their covariance, and the real arm's DH."""
    if model == "kinematic":
        real = perturb_dh(UR5_DH, length_sigma=param["length"], angle_sigma=param["angle"],
                          joint_offset_sigma=param["angle"], random_state=rng)
    else:
        real = UR5_DH
    G_true = forward_kinematics(q, real)
    n = q.shape[0]
    if model == "none":
        return G_true, G_true.copy(), None, real
    if model == "twist":
        xi = _draw(rng, _sqrt_psd(param), n, dof)
        cov = np.broadcast_to(param, (n, 6, 6)).copy()
        return G_true, G_true @ geo.se3_exp(xi), cov, real
    # "joints" and "kinematic": encoder noise through the nominal model.
    s = param["encoder"]
    e = _draw(rng, np.diag(s), n, dof)
    J = body_jacobian(q, UR5_DH)
    cov = (J * (s * s)[None, None, :]) @ np.swapaxes(J, 1, 2)
    return G_true, forward_kinematics(q + e, UR5_DH), cov, real


def _camera_measurements(rng, model, param, C_true, camera, dof):
    """Measured target2cam (metres) and the measurement covariance."""
    n = C_true.shape[0]
    if model == "none":
        return C_true.copy(), None
    if model == "pnp":
        return simulate_pnp(C_true, camera=camera, pixel_sigma=param, tails=dof, random_state=rng)
    e = _draw(rng, _sqrt_psd(param), n, dof)
    C = C_true.copy()
    C[:, :3, :3] = geo.so3_exp(e[:, :3]) @ C_true[:, :3, :3]
    C[:, :3, 3] = C_true[:, :3, 3] + e[:, 3:]
    return C, np.broadcast_to(param, (n, 6, 6)).copy()


def _describe(cam_model, cam_param, rob_model, rob_param, cam_dof, rob_dof, scale):
    """The effective noise levels, in the scene's unit, for ``Scene.noise_model``."""
    info = {"camera_noise": cam_model, "robot_noise": rob_model,
            "camera_tails": cam_dof, "robot_tails": rob_dof}
    if cam_model == "pnp":
        info["pixel_sigma"] = cam_param
    elif cam_model != "none":
        info["camera_covariance"] = _rescale_cov(cam_param, scale)
    if rob_model == "twist":
        info["twist_covariance"] = _rescale_cov(rob_param, scale)
    elif rob_model in ("joints", "kinematic"):
        info["encoder_sigma"] = rob_param["encoder"].copy()
    if rob_model == "kinematic":
        info["dh_length_sigma"] = rob_param["length"] * scale
        info["dh_angle_sigma"] = rob_param["angle"]
    return info


# --------------------------------------------------------------------------- scenes

def rig_scene(n_poses, *, setup="eye_in_hand", camera_noise="anisotropic", robot_noise="twist",
              camera_sigma=None, robot_sigma=None, tails=None, camera=None, spread=1.0, scale=1.0,
              random_state=None):
    """A recording of a simulated UR5 rig with realistic robot and camera errors.

    Eye-in-hand, the camera sits on the flange (3-8 cm off its axis, looking along it, tilted
    by a few degrees) and a 9 x 6 chessboard lies on the table 0.3-0.8 m away; eye-to-hand,
    the camera stands 0.8-1.1 m in front of the robot and the board is on the flange.  Each
    station's joint angles are drawn around a nominal configuration, then two joints re-aim
    the view so the board's centre is near the image centre; stations whose board leaves the
    image, is too near or too far, or is seen at more than ``camera.max_view_angle_deg`` are
    drawn again.  Views differ by rotations of tens of degrees about well spread axes.

    Parameters
    ----------
    n_poses : int
        Number of stations (>= 2; at least 3 for a well-posed problem).
    setup : {"eye_in_hand", "eye_to_hand"}, default "eye_in_hand"
        For ``"eye_to_hand"`` the ``R_gripper2base``/``t_gripper2base`` fields hold
        **base2gripper** (what cv2 must be given) and X is cam2base; ``T_gripper2base``
        always holds gripper2base.
    camera_noise : {"anisotropic", "isotropic", "pnp", "none"}, default "anisotropic"
        Camera model (module docstring).
    robot_noise : {"twist", "joints", "kinematic", "none"}, default "twist"
        Robot model (module docstring).
    camera_sigma : optional
        The camera model's noise level, lengths in the scene's unit:

        - ``"isotropic"``: ``(rotation_sigma, translation_sigma)`` per axis (radians,
          length), default ``(0.03 deg, 0.1 mm)``; or a (6, 6) covariance;
        - ``"anisotropic"``: a (6, 6) covariance of ``(w, v)``, or
          ``(rotation_sigma, translation_sigma)`` given to :func:`camera_covariance`
          (its default: tilt 0.05 deg, lateral 0.05 mm, depth 0.2 mm);
        - ``"pnp"``: the pixel noise, default 0.3 px.
    robot_sigma : optional
        The robot model's noise level, lengths in the scene's unit:

        - ``"twist"``: ``(rotation_sigma, translation_sigma)`` per axis of the flange twist
          (radians, length), default ``(0.01 deg, 0.1 mm)``; or a (6, 6) covariance;
        - ``"joints"``: encoder noise (radians), one number or one per joint, default
          0.01 deg;
        - ``"kinematic"``: ``(encoder_sigma, dh_length_sigma, dh_angle_sigma)``, default
          ``(0.01 deg, 0.5 mm, 0.05 deg)``; the DH angle error applies to every ``alpha``
          and every joint zero offset.
    tails : None, float or (float, float)
        Student-t degrees of freedom for both noises, or ``(camera, robot)``; None for
        Gaussian noise.  For ``"pnp"`` they apply to the pixel noise.
    camera : PnPCamera, optional
        Intrinsics and board (used to draw the stations for every camera model) and the
        PnP pipeline's systematic errors (used by ``"pnp"``).
    spread : float, default 1.0
        Multiplies the ranges of the joint motions (smaller: a less varied trajectory).
    scale : float, default 1.0
        Multiplies every length (1000 for millimetres).  The draws do not depend on it.
    random_state : None, int or numpy.random.Generator
        Seed or generator, normalised with ``numpy.random.default_rng``.

    Returns
    -------
    Scene
        With the optional fields set: ``T_gripper2base_true`` and ``T_target2cam_true``
        (the noise-free poses, ``G X C = Y`` exactly), ``cov_target2cam`` and
        ``cov_gripper2base`` ((n, 6, 6) in the module's tangent conventions, None for a
        ``"none"`` model) and ``noise_model``: a dict of the models and effective levels
        (``camera_noise``, ``robot_noise``, ``camera_tails``, ``robot_tails``, and as
        they apply ``pixel_sigma``, ``camera_covariance``, ``twist_covariance``,
        ``encoder_sigma``, ``dh_length_sigma``, ``dh_angle_sigma``, all in the scene's
        unit), the ``spread``, the stations' true ``joint_angles`` (n, 6) in radians, and
        ``dh_true``, the real arm's :class:`DHParameters` in metres (the nominal
        :data:`UR5_DH` unless the robot model is ``"kinematic"``); and
        ``X_identifiable``, ``Y_identifiable``: under ``"kinematic"`` the fixed transforms
        with the model error's constant end parts folded in (:func:`kinematic_absorption`),
        which the reported poses determine and ``X_true`` does not; otherwise equal to
        ``X_true`` and ``Y_true``.

    Notes
    -----
    The geometry (X, Y and the joint angles) is drawn first, from the generator; the robot
    and camera noises then come from two generators seeded from it, so changing one noise
    model or level leaves the geometry and the other noise's draws unchanged.  Under
    ``"kinematic"`` the real arm is the perturbed one, so the true poses (and the camera's
    view of the target) differ slightly from those of the other robot models.

    ``cov_gripper2base`` is the covariance of the flange twist ``xi`` with
    ``G_meas = G_ref se3_exp(xi)``; for the encoder models it is the first-order
    ``J Sigma_q J^T`` (:func:`body_jacobian`) about the nominal model's pose, and for
    ``"kinematic"`` it leaves out the systematic model error.  ``cov_target2cam`` for
    ``"pnp"`` is the white part of the error (:func:`simulate_pnp`).
    """
    n = _check_n(n_poses)
    setup = _check_setup(setup)
    camera = _check_camera(camera)
    scale = _check_scale(scale)
    spread = _nonneg("spread", spread)
    if not 0 < spread <= 2:
        raise InvalidInputError(f"spread must lie in (0, 2], got {spread!r}")
    cam_model, cam_param = _camera_spec(camera_noise, camera_sigma, scale)
    rob_model, rob_param = _robot_spec(robot_noise, robot_sigma, scale)
    cam_dof, rob_dof = _tails_spec(tails)
    if cam_model == "pnp":
        require_extra("opencv", "camera_noise='pnp'")
    rng = np.random.default_rng(random_state)

    X, Y, q = _stations(rng, setup, n, camera, spread)
    robot_seed, camera_seed = rng.integers(np.iinfo(np.int64).max, size=2)
    G_true, G_meas, cov_G, real_dh = _robot_measurements(
        np.random.default_rng(robot_seed), rob_model, rob_param, q, rob_dof)
    C_true = _camera_poses(setup, X, Y, G_true)
    C_meas, cov_C = _camera_measurements(
        np.random.default_rng(camera_seed), cam_model, cam_param, C_true, camera, cam_dof)

    X_id, Y_id = _identifiable(setup, X, Y, real_dh)
    X_s, Y_s, G_true_s, G_s, C_true_s, C_s, X_id_s, Y_id_s = (
        _scaled(T, scale) for T in (X, Y, G_true, G_meas, C_true, C_meas, X_id, Y_id))
    # cv2's robot input: gripper2base eye-in-hand, base2gripper eye-to-hand.
    H_s = G_s if setup == "eye_in_hand" else geo.se3_inverse(G_s)
    info = _describe(cam_model, cam_param, rob_model, rob_param, cam_dof, rob_dof, scale)
    info.update(spread=spread, joint_angles=q.copy(), dh_true=real_dh)
    return scene_of(
        setup, H_s, G_s, C_s, X_s, Y_s,
        T_gripper2base_true=G_true_s,
        T_target2cam_true=C_true_s,
        cov_target2cam=_rescale_cov(cov_C, scale),
        cov_gripper2base=_rescale_cov(cov_G, scale),
        noise_model=info,
        X_identifiable=X_id_s,
        Y_identifiable=Y_id_s,
    )


def random_rig_scene(n_poses, *, setup=None, camera_models=("isotropic", "anisotropic", "pnp"),
                     robot_models=("twist", "joints", "kinematic"), camera=None, scale=1.0,
                     random_state=None):
    """A rig scene with a random mixture of noise models, levels, tails and trajectory.

    For benchmarks that should not favour one noise model: each call draws, from its
    generator, the setup (when `setup` is None), one camera model of `camera_models` and
    one robot model of `robot_models`, each noise level as the model's default times a
    factor log-uniform in [0.5, 2], Student-t tails with probability 1/2 for each noise
    (degrees of freedom among 3, 4, 6 and 10), and the trajectory's spread uniform in
    [0.5, 1]; then calls :func:`rig_scene` with the same generator.

    Parameters
    ----------
    n_poses : int
    setup : {None, "eye_in_hand", "eye_to_hand"}, default None
        None draws it (each with probability 1/2).
    camera_models : sequence of str, default ("isotropic", "anisotropic", "pnp")
        Camera models to draw from; leave out ``"pnp"`` when OpenCV is not installed.
    robot_models : sequence of str, default ("twist", "joints", "kinematic")
    camera : PnPCamera, optional
    scale : float, default 1.0
    random_state : None, int or numpy.random.Generator

    Returns
    -------
    Scene
        ``scene.noise_model`` records what was drawn.
    """
    camera_models = tuple(camera_models)
    robot_models = tuple(robot_models)
    for name, models, valid in (("camera_models", camera_models, CAMERA_NOISE_MODELS),
                                ("robot_models", robot_models, ROBOT_NOISE_MODELS)):
        if not models or any(m not in valid for m in models):
            raise InvalidInputError(
                f"{name} must be a non-empty sequence of {valid}, got {models!r}")
    if setup is not None:
        _check_setup(setup)
    scale = _check_scale(scale)
    rng = np.random.default_rng(random_state)
    drawn_setup = rng.choice(["eye_in_hand", "eye_to_hand"])
    setup = str(drawn_setup) if setup is None else setup
    cam_model = camera_models[rng.integers(len(camera_models))]
    rob_model = robot_models[rng.integers(len(robot_models))]
    cam_factor, rob_factor = np.exp(rng.uniform(np.log(0.5), np.log(2.0), size=2))
    dofs = (3.0, 4.0, 6.0, 10.0)
    heavy = rng.uniform(size=2) < 0.5
    picks = rng.integers(len(dofs), size=2)
    tails = tuple(dofs[p] if h else None for h, p in zip(heavy, picks))
    spread = rng.uniform(0.5, 1.0)

    if cam_model == "isotropic":
        camera_sigma = (cam_factor * _DEFAULT_ISOTROPIC[0],
                        cam_factor * _DEFAULT_ISOTROPIC[1] * scale)
    elif cam_model == "anisotropic":
        camera_sigma = _rescale_cov(cam_factor ** 2 * camera_covariance(), scale)
    elif cam_model == "pnp":
        camera_sigma = cam_factor * _DEFAULT_PIXEL
    else:
        camera_sigma = None
    if rob_model == "twist":
        robot_sigma = (rob_factor * _DEFAULT_TWIST[0], rob_factor * _DEFAULT_TWIST[1] * scale)
    elif rob_model == "joints":
        robot_sigma = rob_factor * _DEFAULT_JOINT
    elif rob_model == "kinematic":
        enc, length, angle = _DEFAULT_KINEMATIC
        robot_sigma = (rob_factor * enc, rob_factor * length * scale, rob_factor * angle)
    else:
        robot_sigma = None
    return rig_scene(n_poses, setup=setup, camera_noise=cam_model, robot_noise=rob_model,
                     camera_sigma=camera_sigma, robot_sigma=robot_sigma, tails=tails,
                     camera=camera, spread=spread, scale=scale, random_state=rng)
