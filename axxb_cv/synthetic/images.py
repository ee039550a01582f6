"""Seeded renders of calibration-board images with exact ground truth.

:func:`render_view` draws one grey-level image of a :class:`~axxb_cv.vision._boards.Board`
(chessboard, marker chessboard, ChArUco, asymmetric circle grid) seen by a pinhole camera with
OpenCV's distortion model; :func:`image_scene` draws a whole hand-eye recording (robot poses,
the true X and target pose, the images and the true projections of the feature points).

How an image is made
--------------------
Inverse mapping with area sampling: every pixel is split into ``supersample x supersample``
sub-samples; each sub-sample is undistorted to a normalised ray (Newton's method on OpenCV's
distortion model, checked to a round trip below 1e-6 px), intersected with the board surface
(the plane ``z = 0`` of the target frame, or the bent surface ``z = sum_k c_k b_k(x, y)`` of
:meth:`Board.shape_basis`) and the board's printed appearance is evaluated analytically at the
hit point ``(x, y)``.  A pixel's value is the mean of its sub-samples, i.e. the printed area it
covers, which is what puts the edges, and hence the corners, where they belong.  Pixels whose
four corners see the same print are uniform and take that value directly; only pixels at (or
next to) a transition are supersampled: a 1920 x 1080 view of a flat board renders in about
0.3-1.3 s with ``supersample=4`` (1.1-2.6 s bent), measured on one core of a shared machine.
Then an optional Gaussian blur (``blur_px`` sigma) and additive Gaussian noise, clipped to
``[0, 255]`` and rounded to ``uint8``.

Conventions
-----------
- Pixel ``(u, v)`` with integer coordinates is a pixel *centre*, as in OpenCV; pixel ``(u, v)``
  covers ``[u - 1/2, u + 1/2] x [v - 1/2, v + 1/2]``.  Projection is ``cv2.projectPoints``
  with ``fx, fy, cx, cy`` (the skew entry ``K[0, 1]`` is ignored, as ``projectPoints`` does)
  and 4, 5 or 8 distortion coefficients ``(k1, k2, p1, p2[, k3[, k4, k5, k6]])``.
- The board frame is the target frame of :class:`Board`: its plane is ``z = 0``, the feature
  points are :meth:`Board.object_points`; the camera sees the print from the ``-z`` side.
  Lengths are in the board's unit (metres, millimetres, anything): nothing in the renderer
  depends on the unit.
- Grey levels: dark print ``DARK`` (30), white paper ``WHITE`` (225), the surroundings of
  the board ``BACKGROUND`` (100), so that moderate noise is not clipped.
- Randomness only through ``numpy.random.default_rng(random_state)``; never the global state.

The printed boards
------------------
Every board is printed on white paper that extends at least one square (two circle spacings
for circle grids) beyond the pattern, because OpenCV's detectors need the white border.

- ``chessboard:COLSxROWS:S``: ``(COLS + 1) x (ROWS + 1)`` squares with inner corner ``(j, i)``
  at ``(j S, i S)``; the square covering ``[-S, 0]^2`` (top left in an upright view) is black.
- ``chessboard:...:markers``: the same board with the three circle markers of OpenCV's
  ``gen_pattern.py --type radon_checkerboard -m ...`` (for ``findChessboardCornersSB`` with
  ``CALIB_CB_MARKER``): circles of radius ``0.17 S`` at the centres of the squares
  ``(a0, b0)``, ``(a0, b0 + 1)``, ``(a0 + 1, b0 + 1)`` (square column ``a``, row ``b``
  counted from the top-left square), ``a0 = COLS // 2``, ``b0 = ROWS // 2``: an L of three
  squares at the board's centre, exactly OpenCV's documented example (``-c 15 -r 10 -m 7 4 7 5
  8 5``) for its board size.  A circle is white in a black square and black in a white one.
  OpenCV numbers the corners of such a board in its own way, the same in every view: see
  :func:`marker_corner_order`.
- ``charuco:...``: the image of ``cv2.aruco.CharucoBoard.generateImage`` (at
  :data:`CHARUCO_PX_PER_SQUARE` pixels per square), looked up at each sub-sample (nearest
  texel): the chessboard edges fall on texel boundaries, so they are exact.
- ``circles:COLSxROWS:S``: black discs of radius :data:`CIRCLE_RADIUS` ``x S`` (OpenCV's
  ``gen_pattern.py`` default, spacing / 5) at the object points.  On a bent board the discs
  are discs in the ``(x, y)`` parametrisation of the surface.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np

from .. import geometry as geo
from ..errors import InvalidInputError
from ..vision._boards import Board, parse_board
from ..vision._camera import distortion8
from ..vision._intrinsics import as_intrinsics

__all__ = [
    "render_view", "feature_points_3d", "project", "image_scene", "ImageScene",
    "marker_squares", "marker_corner_order", "default_camera", "DARK", "WHITE", "BACKGROUND",
]

#: Grey level of the printed dark areas.
DARK = 30.0
#: Grey level of the white paper.
WHITE = 225.0
#: Grey level of whatever is behind the board (pixels whose rays miss it).
BACKGROUND = 100.0
#: Radius of the circles of a circle grid, as a fraction of the spacing (gen_pattern.py's 1/5).
CIRCLE_RADIUS = 0.2
#: Radius of the marker circles of a marker chessboard, as a fraction of the square
#: (gen_pattern.py's radon checkerboard).
MARKER_RADIUS = 0.17
#: Texels per square of the ChArUco texture.
CHARUCO_PX_PER_SQUARE = 240


# Reflectance codes of the print: 0 dark, 1 white, and the background in between.
_BACKGROUND_REFLECTANCE = (BACKGROUND - DARK) / (WHITE - DARK)


# ----------------------------------------------------------------------------------------
# the printed board
# ----------------------------------------------------------------------------------------
def marker_squares(board: Board) -> np.ndarray:
    """The squares that carry a circle marker on a marker chessboard, shape ``(3, 2)`` int.

    Each row is ``(a, b)``: square column ``a`` (0 .. COLS) and row ``b`` (0 .. ROWS)
    counted from the square ``[-S, 0]^2`` of the board frame, so square ``(a, b)`` covers
    ``x in [(a - 1) S, a S]``, ``y in [(b - 1) S, b S]``.  The L of three squares at the
    board's centre that OpenCV's documented example uses (``gen_pattern.py -c 15 -r 10 -m 7 4
    7 5 8 5``), placed the same way for any board size.
    """
    a0, b0 = board.cols // 2, board.rows // 2
    return np.array([[a0, b0], [a0, b0 + 1], [a0 + 1, b0 + 1]])


def marker_corner_order(board) -> np.ndarray:
    """How ``cv2.findChessboardCornersSB(..., flags=CALIB_CB_MARKER)`` numbers the corners of
    a marker chessboard drawn by this module, shape ``(n_points,)`` int.

    Entry ``k`` is the index into :meth:`Board.object_points` of the ``k``-th corner OpenCV
    returns: ``object_points()[marker_corner_order(board)]`` are the object points of the
    detected corners, in the detector's order.

    OpenCV starts at the inner corner ``(0, (ROWS - 1) S)`` of the board frame and runs along
    ``+x`` in rows of ``COLS``, the rows going towards ``-y``: the board's rows in reverse
    order.  That numbering is a mirror image of :meth:`Board.object_points` (the same points
    seen from the other side of the board: OpenCV's frame for this board is the target frame
    turned by 180 deg about the line ``y = (ROWS - 1) S / 2`` of its plane, its ``z`` towards
    the camera), and it is the same in every view: it follows the L of the markers, not the
    image.  Measured with OpenCV 5.1 on renders of 9x6, 8x5, 10x7, 7x7, 11x8 and 14x9 marker
    boards, three views each, turned in the plane by 0, 35, 90, 180 and 270 deg.
    """
    board = parse_board(board)
    if board.kind != "chessboard" or not board.markers:
        raise InvalidInputError(f"marker_corner_order: {board.spec} is not a marker chessboard")
    per_row, rows = board.point_grid
    return np.flipud(np.arange(board.n_points).reshape(rows, per_row)).ravel()


def _margin(board: Board) -> float:
    """White paper beyond the pattern, in the board's unit."""
    return 2.0 * board.square if board.kind == "circles" else float(board.square)


def _pattern_box(board: Board) -> tuple[float, float, float, float]:
    """``(x0, y0, x1, y1)`` of the printed pattern in the board frame (circle grids: the
    circle centres' field grown by the radius, so that no disc is cut)."""
    s = float(board.square)
    if board.kind == "chessboard":
        return -s, -s, board.cols * s, board.rows * s
    if board.kind == "charuco":
        return 0.0, 0.0, board.cols * s, board.rows * s
    r = CIRCLE_RADIUS * s
    return -r, -r, (2 * board.cols - 1) * s + r, (board.rows - 1) * s + r


def _paper_box(board: Board) -> tuple[float, float, float, float]:
    """``(x0, y0, x1, y1)`` of the paper (pattern and white margin) in the board frame."""
    x0, y0, x1, y1 = _pattern_box(board)
    m = _margin(board)
    return x0 - m, y0 - m, x1 + m, y1 + m


@functools.lru_cache(maxsize=8)
def _charuco_texture(board: Board) -> np.ndarray:
    """OpenCV's own image of a ChArUco board, ``CHARUCO_PX_PER_SQUARE`` texels per square,
    no margin, as reflectance in [0, 1]; texel ``(r, c)`` covers board coordinates
    ``[c, c + 1] x [r, r + 1]`` times ``square / CHARUCO_PX_PER_SQUARE``."""
    import cv2

    dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, board.dictionary))
    cv_board = cv2.aruco.CharucoBoard((board.cols, board.rows), float(board.square),
                                      float(board.marker), dictionary)
    p = CHARUCO_PX_PER_SQUARE
    image = cv_board.generateImage((board.cols * p, board.rows * p), marginSize=0, borderBits=1)
    texture = image.astype(np.float64) / 255.0
    texture.setflags(write=False)
    return texture


def _reflectance(board: Board, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """The print at board coordinates ``(x, y)``: 0 dark, 1 white, background outside.

    ``x`` and ``y`` are same-shape float arrays (NaN for rays that miss the surface).
    """
    s = float(board.square)
    out = np.full(x.shape, _BACKGROUND_REFLECTANCE)
    px0, py0, px1, py1 = _paper_box(board)
    with np.errstate(invalid="ignore"):
        paper = (x >= px0) & (x < px1) & (y >= py0) & (y < py1)
    out[paper] = 1.0
    xp, yp = x[paper], y[paper]
    x0, y0, x1, y1 = _pattern_box(board)
    inside = (xp >= x0) & (xp < x1) & (yp >= y0) & (yp < y1)
    xi, yi = xp[inside], yp[inside]
    value = np.ones(xi.shape)
    if board.kind == "chessboard":
        # Square (a, b) covers [(a - 1) s, a s] x [(b - 1) s, b s]; (0, 0) is black.
        a = np.floor(xi / s).astype(np.int64) + 1
        b = np.floor(yi / s).astype(np.int64) + 1
        black = (a + b) % 2 == 0
        value = np.where(black, 0.0, 1.0)
        if board.markers:
            r2 = (MARKER_RADIUS * s) ** 2
            for ma, mb in marker_squares(board):
                disc = (xi - (ma - 0.5) * s) ** 2 + (yi - (mb - 0.5) * s) ** 2 < r2
                # white circle in a black square, black circle in a white one
                value[disc] = 1.0 if (ma + mb) % 2 == 0 else 0.0
    elif board.kind == "charuco":
        texture = _charuco_texture(board)
        scale = CHARUCO_PX_PER_SQUARE / s
        col = np.clip(np.floor(xi * scale).astype(np.int64), 0, texture.shape[1] - 1)
        row = np.clip(np.floor(yi * scale).astype(np.int64), 0, texture.shape[0] - 1)
        value = texture[row, col]
    else:
        # Nearest circle: row i = round(y / s), then column j from x = (2 j + i mod 2) s.
        # A disc (radius < s / 2) lies within its row's band, so this finds the only candidate.
        i = np.clip(np.rint(yi / s), 0, board.rows - 1)
        j = np.clip(np.rint((xi / s - i % 2) / 2.0), 0, board.cols - 1)
        cx, cy = (2.0 * j + i % 2) * s, i * s
        disc = (xi - cx) ** 2 + (yi - cy) ** 2 < (CIRCLE_RADIUS * s) ** 2
        value = np.where(disc, 0.0, 1.0)
    in_paper = np.ones(xp.shape)
    in_paper[inside] = value
    out[paper] = in_paper
    return out


# ----------------------------------------------------------------------------------------
# the camera
# ----------------------------------------------------------------------------------------
def _camera(camera_matrix, dist_coeffs):
    """Validated ``(K (3, 3), k (8,))``: the checks of :func:`axxb_cv.vision._intrinsics.as_intrinsics`,
    the coefficients as the camera model's eight (:func:`axxb_cv.vision._camera.distortion8`)."""
    intr = as_intrinsics(camera_matrix, dist_coeffs)
    return intr.camera_matrix, distortion8(intr.dist_coeffs)


def _distort(x, y, k):
    """OpenCV's distortion of normalised coordinates, with its 2x2 Jacobian."""
    k1, k2, p1, p2, k3, k4, k5, k6 = k
    r2 = x * x + y * y
    num = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
    den = 1.0 + r2 * (k4 + r2 * (k5 + r2 * k6))
    radial = num / den
    d_num = k1 + r2 * (2.0 * k2 + 3.0 * k3 * r2)
    d_den = k4 + r2 * (2.0 * k5 + 3.0 * k6 * r2)
    d_radial = (d_num * den - num * d_den) / (den * den)   # d radial / d r2
    xy = x * y
    xd = x * radial + 2.0 * p1 * xy + p2 * (r2 + 2.0 * x * x)
    yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * xy
    j11 = radial + 2.0 * x * x * d_radial + 2.0 * p1 * y + 6.0 * p2 * x
    j12 = 2.0 * xy * d_radial + 2.0 * p1 * x + 2.0 * p2 * y
    j22 = radial + 2.0 * y * y * d_radial + 6.0 * p1 * y + 2.0 * p2 * x
    return xd, yd, j11, j12, j22


def _pixels_to_rays(u, v, K, k, guess=None, tol_px=1e-6):
    """Normalised coordinates ``(x, y)`` of the rays of pixels ``(u, v)`` (exact undistortion).

    Newton's method on OpenCV's distortion model, from ``guess`` (a pair of arrays like ``u``)
    or from the undistorted coordinates.  It stops when the round trip (distorting back, in
    pixels) is below ``1e-9 px``, and raises if it cannot get below ``tol_px``: the residual
    is evaluated at the returned point, so that is the check of the round trip.
    """
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    xd, yd = (u - cx) / fx, (v - cy) / fy
    if not np.any(k):
        return xd, yd
    x, y = (xd.copy(), yd.copy()) if guess is None else (guess[0].copy(), guess[1].copy())
    worst = np.inf
    for _ in range(30):
        ex, ey, j11, j12, j22 = _distort(x, y, k)
        ex -= xd
        ey -= yd
        worst = max(np.max(np.abs(ex), initial=0.0) * fx, np.max(np.abs(ey), initial=0.0) * fy)
        if not worst > 1e-9:
            break
        det = j11 * j22 - j12 * j12
        x -= (j22 * ex - j12 * ey) / det
        y -= (j11 * ey - j12 * ex) / det
    if not worst < tol_px:
        raise InvalidInputError(
            f"the distortion model cannot be inverted inside the board's image region "
            f"(round-trip error {worst:.3g} px > {tol_px:g} px): the distortion is not "
            f"monotonic there")
    return x, y


# ----------------------------------------------------------------------------------------
# rays and the board surface
# ----------------------------------------------------------------------------------------
def _check_shape(board: Board, shape):
    if shape is None:
        return None
    c = np.asarray(shape, dtype=np.float64).ravel()
    if c.shape != (3,) or not np.all(np.isfinite(c)):
        raise InvalidInputError(f"shape: expected 3 finite coefficients (or None), got {shape!r}")
    return None if not np.any(c) else c


def _surface_z(board: Board, c, x, y):
    """Height of the bent board at ``(x, y)``: ``shape_basis @ c``."""
    return board.shape_basis(np.stack([x.ravel(), y.ravel()], axis=1)).dot(c).reshape(x.shape)


def _intersect(board: Board, c, T, xn, yn):
    """Board coordinates ``(x, y)`` where the rays ``(xn, yn, 1)`` hit the board surface.

    ``T`` is target2cam.  NaN where a ray misses (hits behind the camera or runs parallel).
    On a bent board, secant iterations on the depth ``tau`` along the ray from the plane's
    hit, with a final check that the point is on the surface.
    """
    R, t = T[:3, :3], T[:3, 3]
    o = -R.T @ t                                   # camera centre in the target frame
    e = np.stack([xn, yn, np.ones_like(xn)], axis=-1) @ R   # ray directions (R^T d), target frame
    with np.errstate(divide="ignore", invalid="ignore"):
        tau = -o[2] / e[..., 2]
    if c is not None:
        scale = np.linalg.norm(o)

        def g(tt):
            # signed height of the ray's point above the surface
            return o[2] + tt * e[..., 2] - _surface_z(board, c, o[0] + tt * e[..., 0],
                                                      o[1] + tt * e[..., 1])
        with np.errstate(invalid="ignore"):
            ok = np.isfinite(tau) & (tau > 0)
        # Secant iterations (one surface evaluation each), started from the plane's hit and
        # the fixed-point step from it (the surface's slope taken as zero).
        t_prev = np.where(ok, tau, scale)
        g_prev = g(t_prev)
        tau = t_prev - g_prev / np.where(ok, e[..., 2], 1.0)
        for _ in range(40):
            g_now = g(tau)
            dg = g_now - g_prev
            with np.errstate(divide="ignore", invalid="ignore"):
                step = np.where(dg != 0, g_now * (tau - t_prev) / dg, 0.0)
            ok &= np.isfinite(step)
            step = np.where(ok, step, 0.0)
            t_prev, g_prev = tau, g_now
            tau = tau - step
            # A step of 1e-12 of the camera's distance moves the image of the hit point by
            # about 1e-12 focal lengths: far below any pixel.
            if not np.max(np.abs(step), initial=0.0) > 1e-12 * scale:
                break
        else:
            raise InvalidInputError("shape: the ray / bent-board intersection did not converge "
                                    "(is the bend too strong for this view?)")
        resid = np.abs(g(tau))[ok]
        if resid.size and not resid.max() < 1e-9 * scale:
            raise InvalidInputError(f"shape: the ray / bent-board intersection is off the surface "
                                    f"by {resid.max():.3g} (board unit)")
        tau = np.where(ok, tau, np.nan)
    with np.errstate(invalid="ignore"):
        tau = np.where(tau > 0, tau, np.nan)
    return o[0] + tau * e[..., 0], o[1] + tau * e[..., 1]


def _sample(board, c, T, xn, yn):
    """Reflectance seen along the rays ``(xn, yn, 1)`` (same-shape float arrays)."""
    x, y = _intersect(board, c, T, xn, yn)
    return _reflectance(board, x, y)


def _image_box(board, c, T, K, k, width, height):
    """Pixel bounding box ``(u0, v0, u1, v1)`` (inclusive) of the paper in the image, or None
    when the board is out of view; the whole image when part of it is behind the camera."""
    import cv2

    x0, y0, x1, y1 = _paper_box(board)
    gx, gy = np.meshgrid(np.linspace(x0, x1, 41), np.linspace(y0, y1, 41))
    pts = np.stack([gx.ravel(), gy.ravel(), np.zeros(gx.size)], axis=1)
    if c is not None:
        pts[:, 2] = board.shape_basis(pts) @ c
    depth = pts @ T[2, :3] + T[2, 3]
    if np.any(depth <= 0):
        return 0, 0, width - 1, height - 1
    uv = cv2.projectPoints(pts, cv2.Rodrigues(T[:3, :3])[0], T[:3, 3], K, k)[0].reshape(-1, 2)
    lo = np.floor(uv.min(axis=0)) - 3
    hi = np.ceil(uv.max(axis=0)) + 3
    u0, v0 = max(int(lo[0]), 0), max(int(lo[1]), 0)
    u1, v1 = min(int(hi[0]), width - 1), min(int(hi[1]), height - 1)
    if u0 > u1 or v0 > v1:
        return None
    return u0, v0, u1, v1


# ----------------------------------------------------------------------------------------
# the public renderer
# ----------------------------------------------------------------------------------------
def _transform(T, name="T_target2cam"):
    T = np.asarray(T, dtype=np.float64)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise InvalidInputError(f"{name}: expected a finite 4x4 rigid transform, got shape {T.shape}")
    if geo.orthonormality_error(T[:3, :3]) > 1e-6 or np.linalg.det(T[:3, :3]) <= 0:
        raise InvalidInputError(f"{name}: the rotation block is not a rotation")
    return T


def render_view(board, camera_matrix, dist_coeffs, T_target2cam, image_size, *, shape=None,
                blur_px=0.0, noise_std=0.0, supersample=4, random_state=None) -> np.ndarray:
    """Render one grey-level view of a calibration board.

    Parameters
    ----------
    board : Board or str
        The target (a :class:`~axxb_cv.vision._boards.Board` or its spec string, e.g.
        ``"chessboard:9x6:0.025:markers"``).  Its frame is the target frame; lengths in any
        unit, the same as ``T_target2cam``'s translation.
    camera_matrix : array_like, shape (3, 3)
        ``K``, pixels; ``fx, fy, cx, cy`` are used (the skew entry is ignored, as
        ``cv2.projectPoints`` does).
    dist_coeffs : array_like, shape (4,), (5,) or (8,), or None
        OpenCV's ``(k1, k2, p1, p2[, k3[, k4, k5, k6]])``; None for no distortion.
    T_target2cam : array_like, shape (4, 4)
        Pose of the board in the camera frame (maps target to camera coordinates).
    image_size : (int, int)
        ``(width, height)`` in pixels.
    shape : array_like, shape (3,), optional
        Bend coefficients ``c`` of the board surface ``z = sum_k c_k b_k(x, y)``, ``b`` =
        :meth:`Board.shape_basis` (board unit); None (or zeros) for a flat board.
    blur_px : float
        Standard deviation of the Gaussian blur, pixels (0: none).
    noise_std : float
        Standard deviation of the additive Gaussian noise, grey levels (0: none).
    supersample : int
        Sub-samples per pixel along each axis at the transitions of the print (area sampling).
    random_state : None, int or numpy.random.Generator
        Seed of the noise (``numpy.random.default_rng``).

    Returns
    -------
    ndarray, shape (height, width), uint8
        The image: dark print ~``DARK``, paper ~``WHITE``, surroundings ``BACKGROUND``.
    """
    import cv2

    board = parse_board(board)
    K, k = _camera(camera_matrix, dist_coeffs)
    T = _transform(T_target2cam)
    c = _check_shape(board, shape)
    width, height = (int(v) for v in image_size)
    if width < 1 or height < 1:
        raise InvalidInputError(f"image_size: expected (width, height) > 0, got {image_size!r}")
    n = int(supersample)
    if n < 1:
        raise InvalidInputError(f"supersample: expected a positive integer, got {supersample!r}")
    if blur_px < 0 or noise_std < 0:
        raise InvalidInputError("blur_px and noise_std must be >= 0")

    refl = np.full((height, width), _BACKGROUND_REFLECTANCE)
    box = _image_box(board, c, T, K, k, width, height)
    if box is not None:
        u0, v0, u1, v1 = box
        # The print at the pixel corners: a pixel whose four corners agree is uniform
        # (a straight edge through a square always separates its corners).  Curved edges and
        # features that bulge into a pixel between its corners are caught by marking the
        # neighbours of every non-uniform pixel as well.
        cu = np.arange(u0, u1 + 2, dtype=np.float64) - 0.5
        cv_ = np.arange(v0, v1 + 2, dtype=np.float64) - 0.5
        gu, gv = np.meshgrid(cu, cv_)
        rx, ry = _pixels_to_rays(gu, gv, K, k)
        corners = _sample(board, c, T, rx, ry)
        a, b = corners[:-1, :-1], corners[:-1, 1:]
        cc, d = corners[1:, :-1], corners[1:, 1:]
        mixed = (a != b) | (a != cc) | (a != d)
        mixed = cv2.dilate(mixed.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
        region = a.copy()
        rows, cols = np.nonzero(mixed)
        if rows.size:
            offsets = (np.arange(n) + 0.5) / n - 0.5
            ou, ov = np.meshgrid(offsets, offsets)
            # Chunks keep the temporaries small on strongly textured views.
            chunk = max(1, 2_000_000 // (n * n))
            for start in range(0, rows.size, chunk):
                r, q = rows[start:start + chunk], cols[start:start + chunk]
                su = (u0 + q)[:, None] + ou.ravel()[None, :]
                sv = (v0 + r)[:, None] + ov.ravel()[None, :]
                # Newton starts from the bilinear interpolation of the pixel's corner rays,
                # which is already within ~1e-8 of the answer: one or two steps suffice.
                fu, fv = (ou.ravel() + 0.5)[None, :], (ov.ravel() + 0.5)[None, :]
                guess = [((1 - fv) * ((1 - fu) * g[r, q][:, None] + fu * g[r, q + 1][:, None])
                          + fv * ((1 - fu) * g[r + 1, q][:, None] + fu * g[r + 1, q + 1][:, None]))
                         for g in (rx, ry)]
                sx, sy = _pixels_to_rays(su, sv, K, k, guess=guess)
                region[r, q] = _sample(board, c, T, sx, sy).mean(axis=1)
        refl[v0:v1 + 1, u0:u1 + 1] = region

    image = DARK + (WHITE - DARK) * refl
    if blur_px > 0:
        image = cv2.GaussianBlur(image, (0, 0), sigmaX=float(blur_px), sigmaY=float(blur_px),
                                 borderType=cv2.BORDER_REPLICATE)
    if noise_std > 0:
        image = image + np.random.default_rng(random_state).normal(0.0, float(noise_std), image.shape)
    return np.clip(np.rint(image), 0, 255).astype(np.uint8)


def feature_points_3d(board, shape=None) -> np.ndarray:
    """The true feature points on the (bent) board surface, target frame.

    Parameters
    ----------
    board : Board or str
    shape : array_like, shape (3,), optional
        Bend coefficients (see :func:`render_view`).

    Returns
    -------
    ndarray, shape (n_points, 3)
        ``(x, y, z(x, y))`` with ``(x, y)`` from :meth:`Board.object_points` (OpenCV's
        order) and ``z = shape_basis(points) @ shape`` (0 for a flat board); board unit.
    """
    board = parse_board(board)
    points = board.object_points()
    c = _check_shape(board, shape)
    if c is not None:
        points[:, 2] = board.shape_basis(points) @ c
    return points


def project(board_points, camera_matrix, dist_coeffs, T_target2cam) -> np.ndarray:
    """Pixel positions of target-frame points (``cv2.projectPoints``), the truth for tests.

    Parameters
    ----------
    board_points : array_like, shape (n, 3)
        Points in the target frame (board unit).
    camera_matrix : array_like, shape (3, 3)
    dist_coeffs : array_like, shape (4,), (5,), (8,), or None
    T_target2cam : array_like, shape (4, 4)

    Returns
    -------
    ndarray, shape (n, 2)
        ``(u, v)`` pixel coordinates (integer values at pixel centres).
    """
    import cv2

    K, k = _camera(camera_matrix, dist_coeffs)
    T = _transform(T_target2cam)
    P = np.asarray(board_points, dtype=np.float64).reshape(-1, 3)
    uv = cv2.projectPoints(P, cv2.Rodrigues(T[:3, :3])[0], T[:3, 3], K, k)[0]
    return uv.reshape(-1, 2)


# ----------------------------------------------------------------------------------------
# hand-eye scenes with images
# ----------------------------------------------------------------------------------------
@dataclass(eq=False)
class ImageScene:
    """A seeded hand-eye recording with rendered images and its ground truth.

    Attributes
    ----------
    images : list of ndarray, each (height, width) uint8
        The rendered views ([] when rendered with ``render=False``).
    T_gripper2base : ndarray, shape (n, 4, 4)
        The *measured* robot poses (gripper2base, with ``robot_noise``), in both setups.
    T_gripper2base_true : ndarray, shape (n, 4, 4)
        The true robot poses.
    X : ndarray, shape (4, 4)
        cam2gripper (eye-in-hand) or cam2base (eye-to-hand).
    Y : ndarray, shape (4, 4)
        target2base (eye-in-hand) or target2gripper (eye-to-hand).
    T_target2cam : ndarray, shape (n, 4, 4)
        The true target poses in the camera frame: ``inv(X) inv(G_i) Y`` eye-in-hand,
        ``inv(X) G_i Y`` eye-to-hand (``G_i`` the true gripper2base).
    camera_matrix : ndarray, shape (3, 3)
    dist_coeffs : ndarray, shape (5,) or as given
    image_size : (int, int)
        ``(width, height)``.
    board : Board
    shape : ndarray, shape (3,), or None
        Bend coefficients of the board surface.
    setup : {"eye_in_hand", "eye_to_hand"}
    corners : ndarray, shape (n, n_points, 2)
        True pixel positions of the (bent) feature points in every view, OpenCV's order.
    tilt_deg : ndarray, shape (n,)
        Angle between the optical axis and the board normal in every view, degrees.
    roll_deg : ndarray, shape (n,)
        In-plane rotation of the board in every view, degrees (0: the board's x axis along
        the image's u axis; a half-turn of the board is 180).
    distance : float
        The nominal working distance (board unit) the views were drawn around.
    """

    images: list
    T_gripper2base: np.ndarray
    T_gripper2base_true: np.ndarray
    X: np.ndarray
    Y: np.ndarray
    T_target2cam: np.ndarray
    camera_matrix: np.ndarray
    dist_coeffs: np.ndarray
    image_size: tuple
    board: Board
    shape: np.ndarray | None
    setup: str
    corners: np.ndarray
    tilt_deg: np.ndarray = field(default_factory=lambda: np.zeros(0))
    roll_deg: np.ndarray = field(default_factory=lambda: np.zeros(0))
    distance: float = float("nan")

    @property
    def n_views(self) -> int:
        """Number of views."""
        return int(self.T_target2cam.shape[0])


def default_camera(image_size=(1920, 1080)):
    """The default camera of :func:`image_scene`: ``(camera_matrix (3, 3), dist_coeffs (5,))``.

    Focal length ``0.9 x width`` pixels, principal point a little off the centre
    (``+1.2 %`` of the width, ``-1.5 %`` of the height), and a mild distortion
    ``(k1, k2, p1, p2, k3) = (-0.1, 0.05, 1e-4, -1e-4, 0)``.
    """
    w, h = (float(v) for v in image_size)
    f = 0.9 * w
    K = np.array([[f, 0.0, (w - 1) / 2 + 0.012 * w],
                  [0.0, f, (h - 1) / 2 - 0.015 * h],
                  [0.0, 0.0, 1.0]])
    return K, np.array([-0.1, 0.05, 1e-4, -1e-4, 0.0])


def _look_at(eye, target, roll):
    """cam2target of a camera at ``eye`` looking at ``target`` (target frame), rolled by
    ``roll`` radians about its optical axis; roll 0 puts the camera's x axis as close as
    possible to the board's x axis."""
    f = target - eye
    f = f / np.linalg.norm(f)
    x0 = np.array([1.0, 0.0, 0.0]) - f[0] * f
    x0 /= np.linalg.norm(x0)
    y0 = np.cross(f, x0)
    # Rolling the camera by -roll turns the board's image by +roll.
    xc = np.cos(roll) * x0 - np.sin(roll) * y0
    yc = np.cross(f, xc)
    return geo.make_transform(np.stack([xc, yc, f], axis=1), eye)


def _roll_of(T_target2cam):
    """In-plane rotation (degrees) of the board's x axis in the image."""
    ex = T_target2cam[:3, 0]
    return float(np.degrees(np.arctan2(ex[1], ex[0])))


def _fits(board, c, T, K, k, width, height, border):
    """Whether the whole paper projects inside the image with ``border`` pixels to spare."""
    import cv2

    x0, y0, x1, y1 = _paper_box(board)
    t = np.linspace(0.0, 1.0, 17)
    edge = np.concatenate([
        np.stack([x0 + (x1 - x0) * t, np.full_like(t, y0)], 1),
        np.stack([x0 + (x1 - x0) * t, np.full_like(t, y1)], 1),
        np.stack([np.full_like(t, x0), y0 + (y1 - y0) * t], 1),
        np.stack([np.full_like(t, x1), y0 + (y1 - y0) * t], 1)])
    pts = np.concatenate([edge, np.zeros((edge.shape[0], 1))], axis=1)
    if c is not None:
        pts[:, 2] = board.shape_basis(pts) @ c
    if np.any(pts @ T[2, :3] + T[2, 3] <= 0):
        return False
    uv = cv2.projectPoints(pts, cv2.Rodrigues(T[:3, :3])[0], T[:3, 3], K, k)[0].reshape(-1, 2)
    return bool(np.all(uv[:, 0] >= border) and np.all(uv[:, 0] <= width - 1 - border)
                and np.all(uv[:, 1] >= border) and np.all(uv[:, 1] <= height - 1 - border))


def image_scene(board, n_views, *, setup="eye_in_hand", image_size=(1920, 1080), camera_matrix=None,
                dist_coeffs=None, distance=None, shape=None, blur_px=0.7, noise_std=2.0,
                robot_noise=(0.0, 0.0), random_state=None, render=True, max_tilt_deg=40.0,
                max_roll_deg=None, supersample=4) -> ImageScene:
    """A seeded hand-eye recording of a calibration board, with rendered images.

    Every view sees the whole board (with its white margin) from a different viewpoint: the
    optical axis is tilted from the board normal by up to ``max_tilt_deg`` about a random
    azimuth, aimed near the board's centre, from ``0.85-1.2 x distance``, and rolled in the
    image plane by up to ``max_roll_deg``; consecutive views differ by 10-45 deg of rotation
    where the draw allows it.  The robot poses are solved from those camera poses, so the
    motions are as varied as the views.

    Parameters
    ----------
    board : Board or str
        The target; its square sets the length unit of everything (metres, millimetres...).
    n_views : int
        Number of views (robot stations), >= 2.
    setup : {"eye_in_hand", "eye_to_hand"}
        Eye-in-hand: camera on the gripper, ``X`` cam2gripper, ``Y`` target2base,
        ``T_target2cam_i = inv(X) inv(G_i) Y``.  Eye-to-hand: camera fixed, target on the
        gripper, ``X`` cam2base, ``Y`` target2gripper, ``T_target2cam_i = inv(X) G_i Y``.
    image_size : (int, int)
        ``(width, height)``, pixels.
    camera_matrix, dist_coeffs : array_like, optional
        Defaults from :func:`default_camera`.
    distance : float, optional
        Nominal camera-board distance (board unit); default: the board fills about half the
        image width (or 60 % of its height if that is tighter).
    shape : array_like, shape (3,), optional
        Bend coefficients of the board (see :func:`render_view`).
    blur_px, noise_std : float
        Image blur (pixels) and noise (grey levels), see :func:`render_view`.
    robot_noise : (float, float)
        ``(rot_deg, trans)``: the measured robot poses are ``G_i exp(xi_i)`` with ``xi_i =
        [omega, v]`` Gaussian, ``omega`` of std ``rot_deg`` degrees per axis and ``v`` of std
        ``trans`` (board unit) per axis: noise in the gripper frame.
    random_state : None, int or numpy.random.Generator
        Seed.  The geometry, the robot noise and the image noise are drawn from three
        independent child streams, so changing a noise level keeps the geometry.
    render : bool
        Whether to render the images (False: ``images == []``, everything else identical).
    max_tilt_deg : float
        Largest tilt of the optical axis from the board normal.
    max_roll_deg : float, optional
        Largest in-plane rotation of the board; default 45 deg for a plain chessboard
        (whose corner order OpenCV may flip beyond 90 deg) and 90 deg for boards whose order
        is fixed (marker chessboards, ChArUco, circle grids).
    supersample : int
        Sub-samples per pixel along each axis (see :func:`render_view`).

    Returns
    -------
    ImageScene
    """
    board = parse_board(board)
    if setup not in ("eye_in_hand", "eye_to_hand"):
        raise InvalidInputError(f"setup: expected 'eye_in_hand' or 'eye_to_hand', got {setup!r}")
    n_views = int(n_views)
    if n_views < 2:
        raise InvalidInputError(f"n_views: expected at least 2, got {n_views}")
    width, height = (int(v) for v in image_size)
    K_default, d_default = default_camera((width, height))
    K, k = _camera(K_default if camera_matrix is None else camera_matrix,
                   d_default if dist_coeffs is None else dist_coeffs)
    dist_out = d_default.copy() if dist_coeffs is None else np.asarray(dist_coeffs, float).ravel().copy()
    c = _check_shape(board, shape)
    rot_deg, trans_sigma = (float(v) for v in robot_noise)
    if max_roll_deg is None:
        max_roll_deg = 45.0 if board.symmetric else 90.0

    root = np.random.default_rng(random_state)
    rng_geo, rng_robot, rng_image = root.spawn(3)

    x0, y0, x1, y1 = _paper_box(board)
    paper_w, paper_h = x1 - x0, y1 - y0
    f = 0.5 * (K[0, 0] + K[1, 1])
    if distance is None:
        distance = f * max(paper_w / (0.5 * width), paper_h / (0.6 * height))
    distance = float(distance)
    if not distance > 0:
        raise InvalidInputError(f"distance: expected a positive length, got {distance}")
    pts = board.object_points()
    centre = np.array([(pts[:, 0].min() + pts[:, 0].max()) / 2,
                       (pts[:, 1].min() + pts[:, 1].max()) / 2, 0.0])
    size = max(paper_w, paper_h)

    # Camera viewpoints first (the board fully in view), the robot follows from them.
    views = []
    tilts = []
    previous = None
    for _ in range(n_views):
        best = None
        for attempt in range(200):
            tilt = np.radians(max_tilt_deg) * np.sqrt(rng_geo.uniform())   # uniform over the cap
            azimuth = rng_geo.uniform(0.0, 2 * np.pi)
            roll = np.radians(rng_geo.uniform(-max_roll_deg, max_roll_deg))
            dist = distance * rng_geo.uniform(0.85, 1.2)
            aim = centre + np.array([*rng_geo.uniform(-0.08, 0.08, 2) * size, 0.0])
            # The camera is on the -z side of the board (it sees the print from there).
            direction = np.array([np.sin(tilt) * np.cos(azimuth), np.sin(tilt) * np.sin(azimuth),
                                  -np.cos(tilt)])
            T_t2c = geo.se3_inverse(_look_at(aim + dist * direction, aim, roll))
            for _grow in range(8):
                if _fits(board, c, T_t2c, K, k, width, height, border=0.02 * width):
                    break
                # Back off along the line of sight until the paper fits.
                dist *= 1.1
                T_t2c = geo.se3_inverse(_look_at(aim + dist * direction, aim, roll))
            else:
                continue
            step = None if previous is None else geo.rotation_distance_deg(
                previous[:3, :3], T_t2c[:3, :3])
            if step is None or 10.0 <= step <= 45.0:
                best = (T_t2c, tilt)
                break
            if best is None:
                best = (T_t2c, tilt)
        if best is None:
            raise InvalidInputError("image_scene: no viewpoint shows the whole board; give a "
                                    "larger distance or a smaller board")
        previous = best[0]
        views.append(best[0])
        tilts.append(np.degrees(best[1]))
    C = np.stack(views)

    # X and Y: a plausible rig, lengths in units of the working distance.
    if setup == "eye_in_hand":
        # The camera off the flange by 5-20 % of the working distance, its optical axis
        # within ~20 deg of the tool axis, turned about it at random.
        tilt_X = geo.so3_exp(rng_geo.normal(0.0, 0.3, 3))
        R_X = tilt_X @ geo.so3_exp(np.array([0.0, 0.0, rng_geo.uniform(-np.pi, np.pi)]))
        t_X = distance * np.array([*rng_geo.uniform(-0.12, 0.12, 2), rng_geo.uniform(0.05, 0.2)])
        X = geo.make_transform(R_X, t_X)
        # The board on the table in front of the robot, print side up (its +z points down).
        R_Y = geo.so3_exp(np.array([np.pi, 0.0, 0.0])) @ geo.so3_exp(
            np.array([0.0, 0.0, rng_geo.uniform(-np.pi, np.pi)]))
        t_Y = distance * np.array([rng_geo.uniform(1.0, 1.6), rng_geo.uniform(-0.4, 0.4),
                                   rng_geo.uniform(-0.3, 0.0)])
        Y = geo.make_transform(R_Y, t_Y)
        G = Y @ geo.se3_inverse(C) @ geo.se3_inverse(X)
    else:
        # A fixed camera looking down at the workspace; the board on the flange.
        R_X = geo.so3_exp(np.array([np.pi, 0.0, 0.0])) @ geo.so3_exp(rng_geo.normal(0.0, 0.2, 3))
        t_X = distance * np.array([rng_geo.uniform(0.8, 1.4), rng_geo.uniform(-0.3, 0.3),
                                   rng_geo.uniform(1.0, 1.6)])
        X = geo.make_transform(R_X, t_X)
        R_Y = geo.so3_exp(rng_geo.normal(0.0, 0.3, 3))
        t_Y = distance * np.array([*rng_geo.uniform(-0.1, 0.1, 2), rng_geo.uniform(0.05, 0.15)])
        Y = geo.make_transform(R_Y, t_Y)
        G = X @ C @ geo.se3_inverse(Y)
    G_true = G.copy()

    xi = np.concatenate([rng_robot.normal(0.0, np.radians(rot_deg), (n_views, 3)),
                         rng_robot.normal(0.0, trans_sigma, (n_views, 3))], axis=1)
    G_measured = G_true @ geo.se3_exp(xi)

    points = feature_points_3d(board, c)
    corners = np.stack([project(points, K, dist_out, T) for T in C])
    seeds = rng_image.integers(0, 2**63 - 1, size=n_views)
    images = []
    if render:
        images = [render_view(board, K, dist_out, T, (width, height), shape=c, blur_px=blur_px,
                              noise_std=noise_std, supersample=supersample, random_state=int(s))
                  for T, s in zip(C, seeds)]
    return ImageScene(
        images=images, T_gripper2base=G_measured, T_gripper2base_true=G_true, X=X, Y=Y,
        T_target2cam=C, camera_matrix=K, dist_coeffs=dist_out, image_size=(width, height),
        board=board, shape=c, setup=setup, corners=corners, tilt_deg=np.array(tilts),
        roll_deg=np.array([_roll_of(T) for T in C]), distance=distance)
