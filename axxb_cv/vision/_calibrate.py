"""Images and robot poses in, X out: :func:`calibrate_hand_eye_from_images`.

The data flow: detect the target in every view (:mod:`.detection`), intrinsics given or
estimated from the same views (:mod:`.intrinsics`), a PnP pose per view with symmetric boards'
numbering made consistent and outlier views left out (:mod:`.pnp`), the pose-based
maximum-likelihood calibration on those poses as the start, then the reprojection-error
refinement (:mod:`.refinement`), which treats the robot poses as noisy measurements.
"""
from __future__ import annotations

import dataclasses
import os
import re
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .. import geometry as geo
from .._diagnostics import screw_scale
from .._api import HandEyeResult, calibrate_hand_eye
from ..errors import DegenerateMotionError, HandEyeWarning, InvalidInputError
from .._warning_context import ignored_warnings, warn
from .._validation import as_transform_batch
from ._boards import Board, parse_board
from ._camera import distortion8
from .refinement import Refinement, refine_reprojection

__all__ = ["ImageCalibrationResult", "calibrate_hand_eye_from_images",
           "calibrate_robot_world_hand_eye_from_images", "image_files",
           "SHAPE_TEST_QUANTILE"]

_IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".pgm", ".ppm", ".webp")
#: The board-shape test (``board_shape="auto"``): the bend is modelled when the corners'
#: chi-square drops by more than its chi^2_3 quantile at this tail probability.
SHAPE_TEST_QUANTILE = 1e-6


@dataclass(eq=False)
class ImageCalibrationResult(HandEyeResult):
    """:class:`~axxb_cv.HandEyeResult` of a calibration from images.

    Beside the hand-eye fields (X, its covariance from the corner noise estimated from the
    residuals, ``diagnostics``; the motion residuals are those of the PnP poses against X):

    Attributes
    ----------
    n_views : int
        Images given.
    views_used : ndarray of int
        Indices (into the input images) of the views the refinement used.
    views_left_out : list of dict
        ``{"index", "source", "reason"}`` for every view left out.
    per_view_rms_px : ndarray
        Reprojection RMS of each used view after the refinement (pixels).
    reprojection_rms_px : float
        Over every used corner (pixels).
    camera_matrix, dist_coeffs : ndarray
        The intrinsics used (refined when ``refine_intrinsics``); ``intrinsics_source`` says
        where they came from, ``intrinsics_rms_px`` is the reprojection RMS of their estimate
        (``cv2.calibrateCamera``; None when they were given).
    pixel_noise : float
        The corner noise estimated from the residuals (pixels).
    robot_noise : tuple or None
        The robot poses' noise ``(degrees, length)`` estimated (or given); None if exact.
    board_shape : ndarray (3,) or None
        Estimated shape coefficients (:meth:`Board.shape_basis`), None for a flat board.
    board_scale : float or None
        Estimated scale factor of the printed board, None when not estimated.
    expected_error : dict
        ``{"distance", "translation", "rotation_deg"}``: the standard error (RMS over the three
        axes) of a point at the target's median working distance in front of the camera,
        mapped through X (length unit), and of X's rotation (degrees): the figure to compare
        with a tolerance.
    start_X : ndarray (4, 4)
        The pose-based (maximum-likelihood on PnP poses) calibration the refinement started from.
    T_target2cam : ndarray (n_used, 4, 4)
        The PnP poses of the used views.
    """

    n_views: int = 0
    views_used: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    views_left_out: list = field(default_factory=list)
    per_view_rms_px: np.ndarray = field(default_factory=lambda: np.zeros(0))
    reprojection_rms_px: float = float("nan")
    camera_matrix: np.ndarray | None = None
    dist_coeffs: np.ndarray | None = None
    intrinsics_source: str = "given"
    intrinsics_rms_px: float | None = None
    pixel_noise: float = float("nan")
    robot_noise: tuple | None = None
    board: Board | None = None
    board_shape: np.ndarray | None = None
    board_scale: float | None = None
    expected_error: dict = field(default_factory=dict)
    start_X: np.ndarray | None = None
    T_target2cam: np.ndarray | None = None
    refinement: Refinement | None = field(default=None, repr=False)
    detections: list = field(default_factory=list, repr=False)

    def __repr__(self) -> str:
        rv = geo.so3_log(self.R)
        return (f"ImageCalibrationResult(setup={self.setup!r}, views={len(self.views_used)}/"
                f"{self.n_views}, t={np.array2string(self.t, precision=6)}, "
                f"rotvec={np.array2string(rv, precision=6)}, "
                f"reprojection_rms_px={self.reprojection_rms_px:.4g}, "
                f"diagnostics={len(self.diagnostics)})")


def image_files(folder: str) -> list[str]:
    """The image files of a folder, in natural order (``view_2`` before ``view_10``)."""
    if not os.path.isdir(folder):
        raise InvalidInputError(f"images: {folder!r} is not a folder")
    names = [n for n in os.listdir(folder) if n.lower().endswith(_IMAGE_SUFFIXES)]
    if not names:
        raise InvalidInputError(f"images: no image files ({', '.join(_IMAGE_SUFFIXES)}) in {folder!r}")
    return [os.path.join(folder, n) for n in sorted(names, key=_natural_key)]


def _natural_key(name: str):
    return [int(p) if p.isdigit() else p.lower() for p in re.split(r"(\d+)", name)]


def _file_number(path: str) -> int | None:
    numbers = re.findall(r"\d+", os.path.splitext(os.path.basename(path))[0])
    return int(numbers[-1]) if numbers else None


def _as_image_list(images) -> list:
    if isinstance(images, (str, os.PathLike)):
        return image_files(os.fspath(images))
    if isinstance(images, np.ndarray) and images.ndim in (3, 4) and images.dtype != object:
        if images.ndim == 3 and images.shape[-1] in (3, 4) and images.shape[0] > 16:
            raise InvalidInputError("images: one image was given; expected a list of images, "
                                    "a stacked (n, h, w) array or a folder")
        return list(images)
    try:
        out = [os.fspath(im) if isinstance(im, os.PathLike) else im for im in images]
    except TypeError:
        raise InvalidInputError(f"images: expected a folder, a list of paths or arrays, got "
                                f"{type(images).__name__}") from None
    if not out:
        raise InvalidInputError("images: the list is empty")
    return out


def _match(images: list, n_poses: int, match: str) -> list:
    """The images reordered so that image ``k`` goes with robot pose ``k``."""
    if len(images) != n_poses:
        raise InvalidInputError(
            f"{len(images)} images but {n_poses} robot poses (T_gripper2base): one pose per "
            "image is needed, in the same order (or match='filename')")
    if match == "order":
        return images
    if match != "filename":
        raise InvalidInputError(f"match={match!r}; expected 'order' or 'filename'")
    numbers = []
    for k, im in enumerate(images):
        name = im if isinstance(im, str) else getattr(im, "source", None)   # a path, or a Detection's
        number = _file_number(name) if isinstance(name, str) else None
        if number is None:
            raise InvalidInputError(f"match='filename': image {k} ({name if isinstance(name, str) else 'an array'}) "
                                    "has no number in its file name")
        numbers.append(number)
    if len(set(numbers)) != len(numbers):
        dup = sorted({n for n in numbers if numbers.count(n) > 1})
        raise InvalidInputError(f"match='filename': the number(s) {dup} appear in more than one file name")
    # The k-th smallest number goes with pose k: unpadded names (view_2, view_10) sort right.
    return [images[k] for k in np.argsort(numbers, kind="stable")]


def calibrate_hand_eye_from_images(images, T_gripper2base, board: "str | Board", *,
                                   camera_matrix=None, dist_coeffs=None,
                                   setup: str = "eye_in_hand", match: str = "order",
                                   robot_noise: Any = "auto", refine_intrinsics: bool | None = None,
                                   board_scale: bool = False, board_shape: "bool | str" = "auto",
                                   workers: int | None = None, progress: bool | None = None,
                                   pixel_noise: float | None = None) -> ImageCalibrationResult:
    """Calibrate from images of a target and the robot poses at which they were taken.

    Parameters
    ----------
    images : folder, sequence of paths or arrays, or of Detection
        One image per robot pose.  A folder is read in natural file-name order.  Views
        detected before (:func:`~axxb_cv.vision.detect_views`, e.g. to match them to the robot
        by time first) are taken as they are.
    T_gripper2base : array_like, shape (n, 4, 4)
        The robot's gripper2base poses (whatever the setup), lengths in the unit of the board.
    board : Board or str
        The target: ``"chessboard:9x6:0.025"``, ``"chessboard:14x9:20:markers"``,
        ``"charuco:7x5:0.04:0.03:DICT_5X5_100"``, ``"circles:4x11:0.02"``
        (:mod:`axxb_cv.vision._boards`).  Lengths in the robot poses' unit.
    camera_matrix, dist_coeffs : array_like, optional
        The intrinsics (OpenCV's); estimated from the same views with ``cv2.calibrateCamera``
        when omitted.  Read a file with :func:`axxb_cv.vision.read_intrinsics`.
    setup : {"eye_in_hand", "eye_to_hand"}
        Eye-in-hand: the camera on the gripper, the target fixed; X = cam2gripper.
        Eye-to-hand: the camera fixed, the target on the gripper; X = cam2base.
    match : {"order", "filename"}
        Image ``k`` goes with pose ``k`` (``"order"``), or the images sorted by the last number
        in their file names go with the poses in order (``"filename"``).  For time stamps, see
        :func:`axxb_cv.association.match_images`.
    robot_noise : "auto", "exact" or (float, float)
        The robot poses' noise per axis ``(degrees, length)``: estimated from the data
        (``"auto"``), given, or none (``"exact"``).
    refine_intrinsics : bool, optional
        Refine fx, fy, cx, cy and the distortion in the joint problem.  Default: when the
        intrinsics were estimated from these images, yes; when given, no.
    board_scale : bool
        Estimate the printed board's scale factor (printers scale).
    board_shape : bool or "auto"
        Model a bent board (three shape terms, :meth:`Board.shape_basis`); ``"auto"`` models it
        when the corners show a bend beyond their noise (a chi-square test).
    workers, progress
        Detection in parallel processes with a progress bar (:func:`detect_views`).
    pixel_noise : float, optional
        The corners' noise (px); estimated from the residuals when omitted.

    Returns
    -------
    ImageCalibrationResult
        Every diagnostic is also issued as a :class:`~axxb_cv.errors.HandEyeWarning`.

    Raises
    ------
    InvalidInputError
        For a malformed board spec, poses or intrinsics, counts that do not match, images
        none of which shows the target.
    DegenerateMotionError
        When fewer than 3 views are usable, or the views' motions cannot determine X.
    """
    from ._detection import Detection, detect_views
    from ._intrinsics import as_intrinsics, estimate_intrinsics
    from ._pnp import solve_view_poses

    board = parse_board(board)
    if setup not in ("eye_in_hand", "eye_to_hand"):
        raise InvalidInputError(f"setup={setup!r}; expected 'eye_in_hand' or 'eye_to_hand'")
    if board_shape not in (True, False, "auto"):
        raise InvalidInputError(f"board_shape={board_shape!r}; expected True, False or 'auto'")
    robot_noise = _robot_noise_option(robot_noise)
    if pixel_noise is not None and not (np.isfinite(pixel_noise) and pixel_noise > 0):
        raise InvalidInputError(f"pixel_noise={pixel_noise!r}; expected a positive number of pixels or None")
    G_all = as_transform_batch(T_gripper2base, "T_gripper2base")
    image_list = _match(_as_image_list(images), len(G_all), match)
    if all(isinstance(im, Detection) for im in image_list):
        # Views detected before (detect_views): renumbered to their place in this list.
        detections = [dataclasses.replace(d, index=k) for k, d in enumerate(image_list)]
    elif any(isinstance(im, Detection) for im in image_list):
        raise InvalidInputError("images: a mix of Detection objects and images; give one kind")
    else:
        detections = detect_views(image_list, board, workers=workers, progress=progress)
    usable = [d for d in detections if d.ok]
    if not usable:
        first = detections[0].reason if detections else "no images"
        raise InvalidInputError(f"no {board.spec} target found in any of the {len(detections)} "
                                f"images (first: {detections[0].source}: {first})")
    if camera_matrix is None:
        if dist_coeffs is not None:
            raise InvalidInputError("dist_coeffs given without camera_matrix")
        intr = estimate_intrinsics(detections, board, usable[0].image_size)
        refine = True if refine_intrinsics is None else bool(refine_intrinsics)
    else:
        intr = as_intrinsics(camera_matrix, np.zeros(5) if dist_coeffs is None else dist_coeffs)
        refine = False if refine_intrinsics is None else bool(refine_intrinsics)
    K, dist = intr.camera_matrix, distortion8(intr.dist_coeffs)
    # The coefficients refined (with refine_intrinsics): those given or estimated, at least
    # OpenCV's five, at most the model's eight.
    n_dist = min(max(np.asarray(intr.dist_coeffs).size, 5), 8)
    poses = solve_view_poses(detections, board, K, intr.dist_coeffs, T_gripper2base=G_all, setup=setup)
    fixed = poses.detections_fixed or detections
    views = np.asarray(poses.views, int)
    left_out = [{"index": d.index, "source": d.source, "reason": d.reason}
                for d in fixed if not d.ok]
    if len(views) < 3:
        reasons = "; ".join(f"{v['source']}: {v['reason']}" for v in left_out[:5])
        raise DegenerateMotionError(
            f"only {len(views)} of {len(detections)} views are usable (at least 3 are needed): {reasons}")
    G = G_all[views]
    C = np.asarray(poses.T_target2cam, float)
    notes: list[str] = []
    if left_out:
        notes.append(f"{len(left_out)} of {len(detections)} views left out: "
                     + "; ".join(f"view {v['index']} ({os.path.basename(v['source'])}): {v['reason']}"
                                 for v in left_out[:8]) + ("; ..." if len(left_out) > 8 else ""))
    start = _pose_based_start(G, C, setup, notes, board)
    X0 = start.X
    Y0 = start.Y    # maximum likelihood estimates the target's pose with X
    N = board.n_points
    pixels = np.zeros((len(views), N, 2))
    mask = np.zeros((len(views), N), bool)
    for row, k in enumerate(views):
        det = fixed[k]
        pixels[row, det.ids] = det.corners
        mask[row, det.ids] = True
    solve = dict(setup=setup, robot_noise=robot_noise, pixel_noise=pixel_noise,
                 refine_intrinsics=refine, n_dist=n_dist, board_scale=board_scale)
    flat = refine_reprojection(G, pixels, mask, board, K, dist, X0, Y0, board_shape=False, **solve)
    # The bend is fitted in every case: with board_shape=False only to say when the board is
    # not flat.
    bent = refine_reprojection(G, pixels, mask, board, flat.camera_matrix, flat.dist_coeffs,
                               flat.X, flat.Y, board_shape=True,
                               max_iterations=100 if board_shape is not False else 20,
                               noise_start=(flat.pixel_noise, flat.robot_noise), **solve)
    significant, line = _shape_test(flat, bent)
    fit = bent if board_shape is True or (board_shape == "auto" and significant) else flat
    if significant:
        notes.append(line + ("; modelled" if fit is bent else
                             "; pass board_shape=True (or 'auto') to model it"))
    notes += _view_notes(fit, views, fixed)
    X = fit.X
    motions = start._motions    # the views' motions, as the pose-based start formed them
    result = ImageCalibrationResult(
        X=X, method="reprojection", setup=setup, n_motions=motions.n_motions,
        extras={"Y": fit.Y, "pose_based_X": X0}, _motions=motions, _covariance=fit.covariance,
        n_views=len(detections), views_used=views, views_left_out=left_out,
        per_view_rms_px=fit.per_view_rms_px, reprojection_rms_px=fit.rms_px,
        camera_matrix=fit.camera_matrix,
        dist_coeffs=fit.dist_coeffs[:n_dist if refine else np.asarray(intr.dist_coeffs).size],
        intrinsics_source=intr.source, intrinsics_rms_px=intr.rms_px, pixel_noise=fit.pixel_noise, robot_noise=fit.robot_noise,
        board=board, board_shape=fit.board_shape if fit is not flat else None,
        board_scale=fit.board_scale if board_scale else None,
        expected_error=_expected_error(fit.covariance, C), start_X=X0, T_target2cam=C,
        refinement=fit, detections=fixed)
    result.diagnostics = notes
    for line in notes:
        warn(line, HandEyeWarning, stacklevel=2)
    return result


def _robot_noise_option(value):
    """``robot_noise`` checked: "auto", "exact" or ``(degrees, length)`` (non-negative)."""
    if isinstance(value, str):
        if value in ("auto", "exact"):
            return value
    else:
        try:
            rot, length = (float(v) for v in value)
        except (TypeError, ValueError):
            pass
        else:
            if np.isfinite(rot) and np.isfinite(length) and rot >= 0 and length >= 0:
                return "exact" if rot == 0 and length == 0 else (rot, length)
    raise InvalidInputError(f"robot_noise={value!r}; expected 'auto', 'exact' or (degrees, length) "
                            "per axis, e.g. (0.01, 0.05)")


def _pose_based_start(G, C, setup, notes, board) -> HandEyeResult:
    """The pose-based default (maximum likelihood on the PnP poses); its diagnostics kept.

    The camera's lengths are the board's, so a unit mismatch there is the robot file's: the
    note says which unit the robot's translations must be in.
    """
    with ignored_warnings(HandEyeWarning):
        try:
            start = calibrate_hand_eye(G, C, method="maximum_likelihood", setup=setup)
        except DegenerateMotionError as exc:
            raise DegenerateMotionError(f"the views' motions cannot determine X: {exc}") from exc
    for line in start.diagnostics:
        if not line.startswith("unit mismatch"):
            notes.append(line)
            continue
        # No unknown scale to estimate here (the board's is known): the robot file is wrong.
        estimate = screw_scale(start._motions)
        factor = f"{estimate.factor:.3g} times" if estimate is not None else "not"
        notes.append(f"unit mismatch? the camera's lengths, which are the board's ({board.spec}: "
                     f"squares of {board.square:g}), are {factor} the robot's: give the robot's "
                     "translations in the board's unit (metres vs millimetres is a factor of 1000)")
    return start


def _shape_test(flat: Refinement, bent: Refinement):
    """Whether the bend explains more than noise, and a line that says how much."""
    from scipy.special import chdtri  # chi-square quantile, without scipy.stats' import time
    sigma2 = bent.pixel_noise ** 2
    drop = (flat.chi2 - bent.chi2) / sigma2
    significant = bool(drop > chdtri(3, SHAPE_TEST_QUANTILE))
    c = bent.board_shape
    line = (f"the board is not flat: a bend (sag {c[0]:.3g} along x, {c[1]:.3g} along y, twist "
            f"{c[2]:.3g}, in the board's length unit) takes the reprojection RMS from "
            f"{flat.rms_px:.3f} to {bent.rms_px:.3f} px")
    return significant, line


def _view_notes(fit: Refinement, views, detections) -> list[str]:
    """A line for views whose reprojection residual stands far above the others'."""
    rms = fit.per_view_rms_px
    med = float(np.median(rms))
    spread = 1.4826 * float(np.median(np.abs(rms - med)))
    bad = np.flatnonzero((rms > med + 5 * max(spread, 0.05 * med)) & (rms > 2 * med) & (rms > 0.5))
    if not len(bad):
        return []
    listed = ", ".join(f"view {views[k]} ({rms[k]:.2f} px)" for k in bad[:8])
    return [f"views whose corners fit far worse than the others' (median {med:.2f} px): {listed}; "
            "a moved target, a robot pose that does not belong to its image, or a mis-detection"]


def _expected_error(cov: np.ndarray, C: np.ndarray) -> dict:
    """Standard error of a point at the working distance through X, and of X's rotation."""
    d = float(np.median(np.linalg.norm(C[:, :3, 3], axis=1)))
    p = np.array([0.0, 0.0, d])
    # X exp(xi) p = X (p + omega x p + v): the point moves by R_X [-hat(p), I] xi.
    M = np.concatenate([-geo.hat(p), np.eye(3)], axis=1)
    cov_p = M @ cov @ M.T
    return {"distance": d, "translation": float(np.sqrt(np.trace(cov_p))),
            "rotation_deg": float(np.degrees(np.sqrt(np.trace(cov[:3, :3]))))}


def calibrate_robot_world_hand_eye_from_images(images, T_base2gripper, board: "str | Board",
                                               **options: Any):
    """Robot-world/hand-eye calibration (``A_i X = Z B_i``) from images of a target (the world).

    OpenCV's robot-world form: the world is the target's frame, ``A_i`` = world2cam (the
    target's pose in each view), ``B_i`` = base2gripper; it returns X = base2world and
    Z = gripper2cam.  This is the eye-in-hand model of
    :func:`calibrate_hand_eye_from_images` read in those frames (``X = inv(target2base)``,
    ``Z = inv(cam2gripper)``), on the same detection, PnP and refinement.

    Parameters
    ----------
    images, board, **options
        As :func:`calibrate_hand_eye_from_images` (``setup`` is eye-in-hand by definition).
    T_base2gripper : array_like, shape (n, 4, 4)
        The robot's base2gripper poses (cv2.calibrateRobotWorldHandEye's convention).

    Returns
    -------
    RobotWorldResult
        ``X`` base2world, ``Z`` gripper2cam, the per-pose residuals of the PnP poses, the
        joint covariance (12, 12) of ``[xi_X, xi_Z]`` (right perturbations) from the
        refinement, and ``extras["images"]``: the :class:`ImageCalibrationResult`.
    """
    from ..robot_world import RobotWorldResult, pose_residuals

    if options.get("setup", "eye_in_hand") != "eye_in_hand":
        raise InvalidInputError("robot-world calibration from images is eye-in-hand by definition "
                                "(the camera on the gripper, the world = the target): no setup option")
    options.pop("setup", None)
    B_all = as_transform_batch(T_base2gripper, "T_base2gripper")
    with ignored_warnings(HandEyeWarning):
        he = calibrate_hand_eye_from_images(images, geo.se3_inverse(B_all), board, **options)
    X = geo.se3_inverse(he.Y)             # base2world = inv(target2base)
    Z = geo.se3_inverse(he.X)             # gripper2cam = inv(cam2gripper)
    # [xi_Y, xi_X] of the refinement -> [xi_base2world, xi_gripper2cam]: (T exp(xi))^-1 =
    # T^-1 exp(-Ad(T) xi).
    C = he.refinement.covariance_global[:12, :12]
    M = np.zeros((12, 12))
    M[:6, 6:12] = -geo.se3_adjoint(he.Y)
    M[6:, :6] = -geo.se3_adjoint(he.X)
    A = he.T_target2cam
    B = B_all[he.views_used]
    r, _ = pose_residuals(A, B, X, Z)
    result = RobotWorldResult(
        X=X, Z=Z, method="reprojection", n_poses=len(A),
        rotation_residuals_deg=np.degrees(np.linalg.norm(r[:, :3], axis=1)),
        translation_residuals=np.linalg.norm(r[:, 3:], axis=1), covariance=M @ C @ M.T,
        diagnostics=list(he.diagnostics), extras={"images": he})
    for line in result.diagnostics:
        warn(line, HandEyeWarning, stacklevel=2)
    return result
