"""Finding a calibration target's feature points in images.

One function per board kind turns an image into a :class:`Detection`: the ids of the points
found (indices into :meth:`Board.object_points`) and their pixels, in OpenCV's convention (the
origin at the centre of the top-left pixel).  A view that cannot be used is not an exception:
its :class:`Detection` carries the reason, so that a calibration over many images can report
which ones it left out and why.

- chessboards: ``cv2.findChessboardCorners`` (adaptive threshold, normalised image), with
  ``cv2.findChessboardCornersSB`` (``CALIB_CB_EXHAUSTIVE | CALIB_CB_ACCURACY``) when it
  fails; marker boards use SB with ``CALIB_CB_MARKER`` only, since only it reads the markers
  that fix the origin.  Either detector's corners are then refined by ``cv2.cornerSubPix``
  with a window of a third of the square (a quarter on marker boards);
- ChArUco boards: ``cv2.aruco.CharucoDetector`` (OpenCV 4.7 and later, 5.x), partial views
  down to :attr:`Board.min_points`;
- asymmetric circle grids: ``cv2.findCirclesGrid`` with ``CALIB_CB_ASYMMETRIC_GRID`` and a
  blob detector sized for the image (then with ``CALIB_CB_CLUSTERING`` if that fails).

Why this order (measured with OpenCV 5.1 on 24 synthetic views of a 9x6 board at 640 x 480,
a 4x supersampled perspective warp of the board's image; corner RMS error against the exact
projections, median / worst view): sharp images, classic +
cornerSubPix 0.043 / 0.082 px, SB 0.034 / 0.10; blur 0.7 px with noise 2 grey levels,
0.024 / 0.053 against 0.035 / 0.14; blur 1.5 px with noise 4, 0.037 / 0.049 against
0.042 / 0.17.  ``CALIB_CB_NORMALIZE_IMAGE`` made SB ten times worse on blurred images.  On a
marker board SB alone leaves 0.19 px RMS (the circles pull the corners next to them);
cornerSubPix brings it to 0.03 px.

Every detection is checked against the board's geometry: a homography from the object points
must explain the pixels to a fraction of the point spacing, which catches a grid numbered in
an order other than the board's (it happens for circle grids with an even number of rows,
which look the same turned by 180 deg), with the board's handedness, which catches a
mirrored numbering.  SB numbers the rows of marker boards (OpenCV's ``gen_pattern.py`` layout)
from the bottom, a mirror image of :meth:`Board.object_points`: those rows are put back.
Plain chessboards may come numbered from either end (a half-turn, not a mirror):
:func:`axxb_cv.vision._pnp.solve_view_poses` makes that consistent across views.

:func:`detect_views` runs the detection of many images in worker threads.
"""
from __future__ import annotations

import functools
import os
import sys
from collections import Counter
from dataclasses import dataclass, field

import numpy as np

from ..errors import InvalidInputError
from ._boards import Board, parse_board

__all__ = ["Detection", "detect_board", "detect_views"]

#: A detection is rejected when a homography from the board leaves residuals (RMS) above this
#: fraction of the median spacing of neighbouring points in the image.  A wrong numbering
#: misplaces points by whole spacings; lens distortion bends a grid by far less than this
#: over a board (a few pixels at the corners of wide-angle images, against spacings of tens).
_HOMOGRAPHY_TOLERANCE = 0.2
#: Images of at least this many pixels are searched by the SB detector at half size first.
_HALF_SIZE_PIXELS = 1_000_000


@dataclass
class Detection:
    """The feature points of a board found in one image.

    Attributes
    ----------
    index : int
        Position of the image in the input list.
    source : str
        The file path, or ``"images[3]"`` for an array.
    image_size : tuple of int or None
        ``(width, height)`` in pixels; None when the image could not be read.
    ids : ndarray, shape (m,), int
        Indices into ``board.object_points()``, ascending.
    corners : ndarray, shape (m, 2), float64
        Pixel coordinates of those points (OpenCV's convention).
    reason : str or None
        None when the view is usable, else why it is left out.
    numbered : bool
        Whether the board fixed the points' numbering (markers, ChArUco ids, an asymmetric
        grid).  False for a plain chessboard's corners, which may be numbered from either end,
        and for a marker board whose markers could not be read.
    """

    index: int
    source: str
    image_size: tuple[int, int] | None
    ids: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    corners: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    reason: str | None = None
    numbered: bool = True

    @property
    def ok(self) -> bool:
        """Whether the view is usable (no reason to leave it out)."""
        return self.reason is None

    def __repr__(self) -> str:
        state = "ok" if self.ok else f"left out: {self.reason}"
        return (f"Detection(index={self.index}, source={self.source!r}, "
                f"image_size={self.image_size}, points={len(self.ids)}, {state})")


def _cv2():
    try:
        import cv2
    except ImportError as exc:  # pragma: no cover - the vision extra is missing
        raise ImportError("axxb_cv.vision._detection needs OpenCV (opencv-python-headless "
                          "with cv2.aruco); install axxb-cv[opencv]") from exc
    return cv2


# ------------------------------------------------------------------------------ reading
def _read_image(path: str):
    """``(gray uint8 image, None)`` or ``(None, reason)`` for a file path."""
    cv2 = _cv2()
    if not os.path.exists(path):
        return None, f"missing file: {path}"
    try:
        # np.fromfile + imdecode instead of imread: imread cannot open non-ASCII paths on
        # Windows, and it prints to stderr instead of telling why.
        data = np.fromfile(path, dtype=np.uint8)
        img = cv2.imdecode(data, cv2.IMREAD_GRAYSCALE) if data.size else None
    except (OSError, cv2.error):
        img = None
    if img is None:
        return None, f"unreadable image: {path}"
    return img, None


def _as_gray(image, name: str) -> np.ndarray:
    """An array image as 8-bit grayscale; InvalidInputError naming ``name`` otherwise."""
    cv2 = _cv2()
    arr = np.asarray(image)
    if arr.ndim == 3 and arr.shape[2] == 1:
        arr = arr[:, :, 0]
    if arr.ndim not in (2, 3) or (arr.ndim == 3 and arr.shape[2] not in (3, 4)) or min(arr.shape[:2]) < 8:
        raise InvalidInputError(f"{name}: expected an image of shape (h, w), (h, w, 3) or "
                                f"(h, w, 4) of at least 8 x 8 pixels, got shape {arr.shape}")
    if arr.dtype == np.uint8:
        pass
    elif arr.dtype == np.uint16:
        arr = (arr >> 8).astype(np.uint8)
    elif arr.dtype.kind == "f":
        if not np.all(np.isfinite(arr)):
            raise InvalidInputError(f"{name}: the image has NaN or infinite pixels")
        # float images are taken as [0, 1] (skimage, matplotlib) unless they exceed it
        scale = 255.0 if arr.max() <= 1.0 else 1.0
        arr = np.clip(np.rint(arr * scale), 0, 255).astype(np.uint8)
    elif arr.dtype.kind in "iub":
        arr = np.clip(arr, 0, 255).astype(np.uint8)
    else:
        raise InvalidInputError(f"{name}: expected an integer or float image, got dtype {arr.dtype}")
    if arr.ndim == 3:
        arr = cv2.cvtColor(np.ascontiguousarray(arr),
                           cv2.COLOR_BGR2GRAY if arr.shape[2] == 3 else cv2.COLOR_BGRA2GRAY)
    return np.ascontiguousarray(arr)


# ---------------------------------------------------------------------------- detectors
def _pixel_spacing(corners: np.ndarray, board: Board, ids: np.ndarray) -> float:
    """Median image distance between detected points that are neighbours on the board."""
    per_row, _ = board.point_grid
    # a neighbour along the row is id + 1 (same row); for circles the row pitch is 2 s but
    # that only scales the spacing, which is all this is used for
    pos = {int(k): i for i, k in enumerate(ids)}
    d = [np.linalg.norm(corners[pos[k + 1]] - corners[i]) for k, i in pos.items()
         if (k + 1) % per_row and (k + 1) in pos]
    if not d:
        d = [np.linalg.norm(corners[pos[k + per_row]] - corners[i]) for k, i in pos.items()
             if (k + per_row) in pos]
    return float(np.median(d)) if d else float("nan")


def _fit_homography(obj_xy: np.ndarray, corners: np.ndarray):
    """``(rms px, handedness)`` of a homography from board ``(x, y)`` to the pixels.

    ``handedness`` is the sign of the homography's Jacobian determinant at the centroid of the
    points: +1 when the board's x and y axes appear in the image as the image's u and v do
    up to a rotation (the print seen from its front, the ``-z`` side of the target frame),
    -1 for a mirrored numbering.
    """
    cv2 = _cv2()
    H, _ = cv2.findHomography(obj_xy.astype(np.float64), corners.astype(np.float64), 0)
    if H is None or not np.all(np.isfinite(H)):
        return float("inf"), 0
    p = np.c_[obj_xy, np.ones(len(obj_xy))] @ H.T
    rms = float(np.sqrt(np.mean(np.sum((p[:, :2] / p[:, 2:] - corners) ** 2, axis=1))))
    # d(u, v)/d(x, y) at the centroid c: (H[:2, :2] w - h_uv h3^T) / w^2 with w = h3 . (c, 1)
    c = np.r_[obj_xy.mean(axis=0), 1.0]
    w = H[2] @ c
    uv = H[:2] @ c / w
    J = (H[:2, :2] - np.outer(uv, H[2, :2])) / w
    return rms, int(np.sign(np.linalg.det(J)))


def _check_geometry(corners, ids, board: Board):
    """``(ids, corners, reason)``: the detection checked against the board's geometry.

    A homography from the board must explain the pixels (a wrong numbering misplaces points
    by whole spacings) with the board's own handedness (a mirrored numbering fits a
    homography too, but no camera in front of the print sees it).  Marker chessboards are
    the one exception: ``findChessboardCornersSB(CALIB_CB_MARKER)`` numbers the rows of the
    boards of OpenCV's ``gen_pattern.py`` (as drawn by ``axxb_cv.synthetic.images``) from
    the bottom, measured with OpenCV 5.1 in every in-plane rotation; those rows are put
    back in the board's order here.
    """
    if len(ids) < 4:
        return ids, corners, None
    obj = board.object_points()[ids, :2]
    if np.linalg.matrix_rank(obj - obj.mean(axis=0), tol=1e-9 * board.square) < 2:
        return ids, corners, None  # collinear partial ChArUco view: nothing to check, PnP rejects it
    rms, hand = _fit_homography(obj, corners)
    spacing = _pixel_spacing(corners, board, ids)
    if not np.isfinite(rms) or rms > _HOMOGRAPHY_TOLERANCE * spacing:
        return ids, corners, (f"the detected points do not fit the board's grid (homography RMS "
                              f"{rms:.1f} px for a point spacing of {spacing:.1f} px): numbered in "
                              f"another order?")
    if hand < 0 and board.kind == "chessboard" and len(ids) == board.n_points:
        per_row, rows = board.point_grid
        ids = (rows - 1 - ids // per_row) * per_row + ids % per_row
        order = np.argsort(ids)
        ids, corners = ids[order], corners[order]
        rms, hand = _fit_homography(board.object_points()[ids, :2], corners)
    if hand < 0:
        return ids, corners, "the detected points are numbered as a mirror image of the board"
    return ids, corners, None


def _subpix_window(corners: np.ndarray, board: Board) -> int:
    """Half-width of the cornerSubPix window: a third of the square in pixels (a quarter on
    marker boards).

    Wide enough to average the edge gradients, narrow enough never to reach the next corner
    (a window that does pulls corners towards each other on small or tilted boards) nor, on a
    marker board, the circle in the square next to the corner (measured on renders: the worst
    corner next to a marker 0.33 px off with a third, 0.23 px with a quarter).
    """
    spacing = _pixel_spacing(corners, board, np.arange(len(corners)))
    if not np.isfinite(spacing):
        return 5
    return int(np.clip(spacing / (4.0 if board.markers else 3.0), 2, 15))


def _chessboard_sb(img: np.ndarray, size, flags: int, n: int):
    """``findChessboardCornersSB``, on a half-size copy first for large images.

    SB's cost grows with the pixels (about 1 s a view at 1920x1080 with EXHAUSTIVE and
    ACCURACY, a fifth of that at half size), and its corners only seed ``cornerSubPix``,
    which then works at full resolution; the full image is searched when the half-size one
    fails (a board too small to be found there).
    """
    cv2 = _cv2()
    h, w = img.shape[:2]
    if h * w >= _HALF_SIZE_PIXELS:
        small = cv2.resize(img, (w // 2, h // 2), interpolation=cv2.INTER_AREA)
        found, c = cv2.findChessboardCornersSB(small, size, flags=flags)
        if found and c is not None and len(c) == n:
            # pixel centres: u_full + 1/2 = (u_half + 1/2) * (w / w_half)
            scale = np.array([w / (w // 2), h / (h // 2)], dtype=np.float32)
            return True, (c.reshape(-1, 2) + 0.5) * scale - 0.5
    found, c = cv2.findChessboardCornersSB(img, size, flags=flags)
    return bool(found and c is not None and len(c) == n), c


def _chessboard(img: np.ndarray, board: Board):
    cv2 = _cv2()
    size = (board.cols, board.rows)
    n = board.n_points
    c = None
    if not board.markers:
        # the classic detector first: refined by cornerSubPix it measured about as accurate as
        # the SB detector on sharp renders and more accurate on blurred, noisy ones (module notes)
        found, c = cv2.findChessboardCorners(
            img, size, flags=cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE)
        if not (found and c is not None and len(c) == n):
            c = None
    numbered = board.markers
    if c is None:
        # CALIB_CB_NORMALIZE_IMAGE is left out on purpose: it made SB's corners ten times worse
        # on blurred, noisy renders
        flags = cv2.CALIB_CB_EXHAUSTIVE | cv2.CALIB_CB_ACCURACY
        found, c = _chessboard_sb(img, size, flags | (cv2.CALIB_CB_MARKER if board.markers else 0), n)
        if board.markers and not found:
            # Markers that SB cannot read (another layout, too small, blurred away): the
            # corners are still a chessboard's, numbered from either end; the robot's motions
            # decide the numbering as for a plain board (pnp.solve_view_poses).
            found, c = _chessboard_sb(img, size, flags, n)
            numbered = False
        if not found:
            return None, None, f"no {board.spec} found", True
    c = np.ascontiguousarray(c.reshape(-1, 1, 2), dtype=np.float32)
    # cornerSubPix on both detectors' corners: it also removes the bias SB's corners have next
    # to the circles of a marker board (0.19 -> 0.03 px RMS), since the window stops short
    # of the circles
    w = _subpix_window(c.reshape(-1, 2).astype(float), board)
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 100, 1e-4)
    c = cv2.cornerSubPix(img, c, (w, w), (-1, -1), criteria)
    return np.arange(n), c.reshape(-1, 2).astype(np.float64), None, numbered


@functools.lru_cache(maxsize=8)
def _charuco_detector(board: Board):
    cv2 = _cv2()
    aruco = cv2.aruco
    if not hasattr(aruco, "CharucoDetector"):  # pragma: no cover - OpenCV < 4.7
        raise ImportError(f"ChArUco detection needs OpenCV 4.7 or later (cv2.aruco.CharucoDetector); "
                          f"this is OpenCV {cv2.__version__}")
    dictionary = aruco.getPredefinedDictionary(getattr(aruco, board.dictionary))
    # OpenCV stores the lengths as float32; only their ratio matters for detection
    cb = aruco.CharucoBoard((board.cols, board.rows), float(board.square), float(board.marker), dictionary)
    return aruco.CharucoDetector(cb)


def _charuco(img: np.ndarray, board: Board):
    detector = _charuco_detector(board)
    ch_corners, ch_ids, _, marker_ids = detector.detectBoard(img)
    m = 0 if ch_ids is None else len(ch_ids)
    if m == 0:
        n_markers = 0 if marker_ids is None else len(marker_ids)
        return None, None, f"no {board.spec} found ({n_markers} ArUco markers)", True
    ids = np.asarray(ch_ids, dtype=int).ravel()
    corners = np.asarray(ch_corners, dtype=np.float64).reshape(-1, 2)
    if m < board.min_points:
        return ids, corners, f"only {m} of {board.n_points} ChArUco corners (needs {board.min_points})", True
    return ids, corners, None, True


@functools.lru_cache(maxsize=8)
def _blob_detector(image_area: int, n_points: int):
    """A SimpleBlobDetector whose area range fits circles of boards filling up to the image.

    OpenCV's default (25 to 5000 px^2) misses the circles of a board close to a camera of a
    megapixel or more.
    """
    cv2 = _cv2()
    p = cv2.SimpleBlobDetector_Params()
    p.minArea = 12.0
    p.maxArea = max(5000.0, image_area / max(n_points, 1))
    p.minDistBetweenBlobs = 3.0
    return cv2.SimpleBlobDetector_create(p)


def _circles(img: np.ndarray, board: Board):
    cv2 = _cv2()
    size = (board.cols, board.rows)
    flags = cv2.CALIB_CB_ASYMMETRIC_GRID
    blobs = _blob_detector(int(img.shape[0] * img.shape[1]), board.n_points)
    found, c = cv2.findCirclesGrid(img, size, flags=flags, blobDetector=blobs)
    if not (found and c is not None and len(c) == board.n_points):
        # clustering copes with perspective better than the default grid walker
        found, c = cv2.findCirclesGrid(img, size, flags=flags | cv2.CALIB_CB_CLUSTERING, blobDetector=blobs)
    if found and c is not None and len(c) == board.n_points:
        return np.arange(board.n_points), c.reshape(-1, 2).astype(np.float64), None, True
    return None, None, f"no {board.spec} found", True


_DETECTORS = {"chessboard": _chessboard, "charuco": _charuco, "circles": _circles}


def _detect_gray(img: np.ndarray, board: Board):
    """``(ids, corners, reason, numbered)`` for a grayscale uint8 image.

    ``numbered`` is False when the board's own features did not fix the numbering (a marker
    board whose markers were not read): the view may be numbered from either end.
    """
    ids, corners, reason, numbered = _DETECTORS[board.kind](img, board)
    if ids is None:
        return np.zeros(0, dtype=int), np.zeros((0, 2)), reason, numbered
    order = np.argsort(ids, kind="stable")
    ids, corners = ids[order], corners[order]
    if reason is None:
        ids, corners, reason = _check_geometry(corners, ids, board)
    return ids, corners, reason, numbered


def _detect_one(task):
    """Detect the board in one image (a path, read here, or an array)."""
    index, source, image, board = task
    if image is None:
        img, reason = _read_image(source)
        if img is None:
            return Detection(index, source, None, reason=reason)
    else:
        img = image
    size = (int(img.shape[1]), int(img.shape[0]))
    ids, corners, reason, numbered = _detect_gray(img, board)
    return Detection(index, source, size, ids, corners, reason, numbered)


def _task(index, image, board):
    if isinstance(image, (str, os.PathLike)):
        return index, os.fspath(image), None, board
    return index, f"images[{index}]", _as_gray(image, f"images[{index}]"), board


# ---------------------------------------------------------------------------- public API
def detect_board(image, board) -> Detection:
    """Detect the board's feature points in one image.

    Parameters
    ----------
    image : str, os.PathLike or ndarray
        A file path, or an image of shape ``(h, w)`` (grayscale) or ``(h, w, 3|4)``
        (BGR / BGRA, as ``cv2.imread`` gives), uint8, uint16 or float in ``[0, 1]``.
    board : Board or str
        The target, or its spec string (:func:`parse_board`).

    Returns
    -------
    Detection
        With ``index = 0``; ``reason`` says why the view is unusable (a missing or unreadable
        file, no board found, too few ChArUco corners).

    Raises
    ------
    InvalidInputError
        For an array that is not an image, or a bad board spec.
    """
    board = parse_board(board)
    return _detect_one(_task(0, image, board))


def detect_views(images, board, *, workers=None, progress=None) -> list[Detection]:
    """Detect the board in many images, in parallel worker threads.

    Parameters
    ----------
    images : sequence of str, os.PathLike or ndarray
        File paths (read inside the workers, so only the paths travel) or image arrays
        (sent as they are), in any mix.
    board : Board or str
    workers : int, optional
        Worker threads; default ``os.cpu_count()``.  ``0`` or ``1`` detect in this process.
    progress : bool, optional
        Show a tqdm progress bar on stderr; default: when there are more than 8 images and
        stderr is a terminal.

    Returns
    -------
    list of Detection
        One per image, in input order.  All views must share one image size: a view whose
        size differs from the most common one is left out with that reason.

    Notes
    -----
    The workers are threads (``concurrent.futures.ThreadPoolExecutor``): OpenCV's detectors
    and ``cv2.imread`` release the GIL, so threads detect in parallel, and unlike worker
    processes they need no ``if __name__ == "__main__":`` guard in the calling script, no
    start method that cannot deadlock (a forked process inherits the locks of the threads
    it did not copy), and no copy of the images; they were also faster than processes
    (``benchmarks/README.md``).
    """
    board = parse_board(board)
    # one image passed where a list is expected (a stack (n, h, w[, c]) is a list of images)
    single = isinstance(images, (str, os.PathLike)) or (isinstance(images, np.ndarray) and (
        images.ndim == 2 or (images.ndim == 3 and images.shape[-1] in (1, 3, 4))))
    if single:
        raise InvalidInputError("images: expected a sequence of paths or image arrays, got a single "
                                f"{type(images).__name__} image; use detect_board for one image")
    images = list(images)
    tasks = [_task(i, im, board) for i, im in enumerate(images)]
    n = len(tasks)
    if workers is None:
        workers = os.cpu_count() or 1
    workers = int(workers)
    if workers < 0:
        raise InvalidInputError(f"workers: expected a count >= 0, got {workers}")
    if progress is None:
        progress = n > 8 and hasattr(sys.stderr, "isatty") and sys.stderr.isatty()
    from tqdm.auto import tqdm

    results: list[Detection | None] = [None] * n
    with tqdm(total=n, desc=f"detecting {board.kind}", unit="image", disable=not progress,
              file=sys.stderr) as bar:
        if workers <= 1 or n <= 1:
            for k, t in enumerate(tasks):
                results[k] = _detect_one(t)
                bar.update()
        else:
            from concurrent.futures import ThreadPoolExecutor, as_completed

            with ThreadPoolExecutor(max_workers=min(workers, n)) as pool:
                futures = {pool.submit(_detect_one, t): k for k, t in enumerate(tasks)}
                for fut in as_completed(futures):
                    results[futures[fut]] = fut.result()
                    bar.update()
    return _check_sizes(results)


def _check_sizes(results: list[Detection]) -> list[Detection]:
    """Leave out the views whose size differs from the most common (first on ties)."""
    sizes = [d.image_size for d in results if d.image_size is not None]
    if not sizes:
        return results
    counts = Counter(sizes)
    top = max(counts.values())
    common = next(s for s in sizes if counts[s] == top)
    for d in results:
        if d.image_size is not None and d.image_size != common and d.reason is None:
            d.reason = (f"image size {d.image_size[0]}x{d.image_size[1]} differs from the other "
                        f"views' {common[0]}x{common[1]}")
    return results
