"""Camera intrinsics: read from a file, given as arrays, or estimated from board views.

:func:`read_intrinsics` reads

- OpenCV ``cv2.FileStorage`` files, YAML (``%YAML:1.0`` with ``!!opencv-matrix`` nodes) or
  JSON, with the matrix under ``camera_matrix`` (or ``K``, ``cameraMatrix``, ``mtx``), the
  distortion under ``distortion_coefficients`` (or ``dist_coeffs``, ``D``, ``distCoeffs``,
  ``dist``) and optionally ``image_width`` / ``image_height``;
- ROS ``camera_info`` YAML (``camera_calibration``'s ``ost.yaml``): the same key names, but as
  plain mappings ``{rows, cols, data}``, no ``%YAML`` header, ``distortion_model`` and
  ``image_width`` / ``image_height``; also the message layout (``K``, ``D``, ``width``,
  ``height``).

OpenCV's own YAML parser reads most of these, but not block sequences (``data:`` followed by
``- 500.0`` lines, as ``yaml.dump`` writes them); a small reader for that subset of YAML takes
over when OpenCV fails, so that PyYAML is not needed.
"""
from __future__ import annotations

import json
import os
import re
from dataclasses import dataclass

import numpy as np

from ..errors import InvalidInputError
from ._boards import parse_board

__all__ = ["Intrinsics", "read_intrinsics", "estimate_intrinsics", "as_intrinsics",
           "DISTORTION_COUNTS"]

#: Distortion-coefficient counts of OpenCV's models: (k1, k2, p1, p2), + k3, + k4..k6,
#: + thin prism s1..s4, + tilt tx, ty.
DISTORTION_COUNTS = (4, 5, 8, 12, 14)

_MATRIX_KEYS = ("camera_matrix", "K", "cameraMatrix", "mtx", "k")
_DIST_KEYS = ("distortion_coefficients", "dist_coeffs", "D", "distCoeffs", "dist", "d")
_WIDTH_KEYS = ("image_width", "width", "imageWidth")
_HEIGHT_KEYS = ("image_height", "height", "imageHeight")
#: ROS distortion models that are OpenCV's pinhole model (the others are not).
_PINHOLE_MODELS = ("plumb_bob", "rational_polynomial", "")


@dataclass
class Intrinsics:
    """A pinhole camera with OpenCV's distortion model.

    Attributes
    ----------
    camera_matrix : ndarray, shape (3, 3)
        ``[[fx, s, cx], [0, fy, cy], [0, 0, 1]]``, pixels.
    dist_coeffs : ndarray, shape (k,), k in 4, 5, 8, 12, 14
        OpenCV's order ``(k1, k2, p1, p2[, k3[, k4, k5, k6[, s1..s4[, tx, ty]]]])``.
    image_size : (int, int) or None
        ``(width, height)`` the camera was calibrated at, pixels.
    source : str
        The file path, ``"given"``, or ``"estimated from N views"``.
    rms_px : float or None
        Reprojection RMS of the estimate (pixels); None unless estimated.
    """

    camera_matrix: np.ndarray
    dist_coeffs: np.ndarray
    image_size: tuple[int, int] | None
    source: str
    rms_px: float | None = None


def as_intrinsics(camera_matrix, dist_coeffs, *, image_size=None, source="given") -> Intrinsics:
    """Validated :class:`Intrinsics` from arrays.

    Parameters
    ----------
    camera_matrix : array_like, shape (3, 3)
        Finite, ``fx, fy > 0``, last row ``[0, 0, 1]``, ``K[1, 0] = 0``.
    dist_coeffs : array_like, shape (k,) or (1, k), or None
        ``k`` in :data:`DISTORTION_COUNTS`; None or empty for no distortion (five zeros).
    image_size : (int, int), optional
        ``(width, height)``, positive.
    source : str

    Raises
    ------
    InvalidInputError
        Naming the array, what was expected and what came.
    """
    where = "" if source == "given" else f" (from {source})"
    try:
        K = np.asarray(camera_matrix, dtype=float)
    except (TypeError, ValueError):
        raise InvalidInputError(f"camera_matrix{where}: expected a (3, 3) array of numbers, got "
                                f"{type(camera_matrix).__name__}") from None
    if K.size == 9 and K.ndim == 1:
        K = K.reshape(3, 3)  # the flat row-major layout of ROS's K
    if K.shape != (3, 3):
        raise InvalidInputError(f"camera_matrix{where}: expected shape (3, 3), got {K.shape}")
    if not np.all(np.isfinite(K)):
        i = int(np.flatnonzero(~np.isfinite(K.ravel()))[0])
        raise InvalidInputError(f"camera_matrix{where}: entry [{i // 3}, {i % 3}] is {K.ravel()[i]}")
    if K[0, 0] <= 0 or K[1, 1] <= 0:
        raise InvalidInputError(f"camera_matrix{where}: expected positive focal lengths, got "
                                f"fx = {K[0, 0]:g}, fy = {K[1, 1]:g}")
    if not np.allclose(K[2], [0, 0, 1], atol=1e-9) or K[1, 0] != 0:
        raise InvalidInputError(f"camera_matrix{where}: expected [[fx, s, cx], [0, fy, cy], [0, 0, 1]], "
                                f"got {np.array2string(K, precision=4)}")
    if dist_coeffs is None:
        d = np.zeros(5)
    else:
        try:
            d = np.asarray(dist_coeffs, dtype=float)
        except (TypeError, ValueError):
            raise InvalidInputError(f"dist_coeffs{where}: expected an array of numbers, got "
                                    f"{type(dist_coeffs).__name__}") from None
        if d.ndim > 1 and sorted(d.shape)[:-1] != [1] * (d.ndim - 1):
            raise InvalidInputError(f"dist_coeffs{where}: expected a vector, got shape {d.shape}")
        d = d.ravel()
        if d.size == 0:
            d = np.zeros(5)
    if d.size not in DISTORTION_COUNTS:
        raise InvalidInputError(f"dist_coeffs{where}: expected {', '.join(map(str, DISTORTION_COUNTS))} "
                                f"coefficients, got {d.size}")
    if not np.all(np.isfinite(d)):
        i = int(np.flatnonzero(~np.isfinite(d))[0])
        raise InvalidInputError(f"dist_coeffs{where}: coefficient [{i}] is {d[i]}")
    if image_size is not None:
        try:
            w, h = (int(v) for v in image_size)
        except (TypeError, ValueError):
            raise InvalidInputError(f"image_size{where}: expected (width, height), got {image_size!r}") from None
        if w <= 0 or h <= 0:
            raise InvalidInputError(f"image_size{where}: expected positive (width, height), got ({w}, {h})")
        image_size = (w, h)
    return Intrinsics(K.copy(), d.copy(), image_size, source)


# --------------------------------------------------------------------------------- reading
def read_intrinsics(path) -> Intrinsics:
    """Intrinsics from an OpenCV FileStorage (YAML or JSON) or a ROS camera_info YAML file.

    Parameters
    ----------
    path : str or os.PathLike

    Returns
    -------
    Intrinsics
        With ``source`` the path.

    Raises
    ------
    InvalidInputError
        For a missing or unparsable file, a missing key (naming the keys looked for and the
        keys found), a fisheye model, or values that are not a valid camera.
    """
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise InvalidInputError(f"intrinsics file {path!r}: no such file")
    try:
        with open(path, "rb") as fh:
            raw = fh.read()
        text = raw.decode("utf-8-sig")
    except (OSError, UnicodeDecodeError) as exc:
        raise InvalidInputError(f"intrinsics file {path!r}: cannot be read as text ({exc})") from None
    tree = _parse(text, path)
    if not isinstance(tree, dict):
        raise InvalidInputError(f"intrinsics file {path!r}: expected a mapping of keys at the top, "
                                f"got {type(tree).__name__}")

    def find(keys, what, required=True):
        for k in keys:
            if k in tree and tree[k] is not None:
                return k, tree[k]
        if required:
            found = ", ".join(sorted(map(str, tree))) or "none"
            raise InvalidInputError(f"intrinsics file {path!r}: no {what} (looked for "
                                    f"{', '.join(keys)}); keys found: {found}")
        return None, None

    kK, K = find(_MATRIX_KEYS, "camera matrix")
    kD, D = find(_DIST_KEYS, "distortion coefficients", required=False)
    K = _matrix(K, f"intrinsics file {path!r}, key {kK!r}")
    D = None if D is None else _matrix(D, f"intrinsics file {path!r}, key {kD!r}")
    model = tree.get("distortion_model")
    if isinstance(model, str) and model.strip().lower() not in _PINHOLE_MODELS:
        raise InvalidInputError(f"intrinsics file {path!r}: distortion_model {model!r} is not OpenCV's "
                                f"pinhole model (expected one of plumb_bob, rational_polynomial)")
    _, w = find(_WIDTH_KEYS, "width", required=False)
    _, h = find(_HEIGHT_KEYS, "height", required=False)
    size = None
    if w is not None and h is not None:
        try:
            size = (int(float(w)), int(float(h)))
        except (TypeError, ValueError):
            raise InvalidInputError(f"intrinsics file {path!r}: image size {w!r} x {h!r} is not two numbers") from None
        if size == (0, 0):
            size = None  # ROS writes 0 x 0 for an unknown size
    return as_intrinsics(K, D, image_size=size, source=path)


def _matrix(value, where: str) -> np.ndarray:
    """A matrix from an ndarray, a ``{rows, cols, data}`` mapping or a (nested) list."""
    if isinstance(value, dict):
        if "data" not in value:
            raise InvalidInputError(f"{where}: expected a matrix with a 'data' entry, got keys "
                                    f"{', '.join(map(str, value)) or 'none'}")
        data = value["data"]
        try:
            arr = np.asarray(data, dtype=float).ravel()
        except (TypeError, ValueError):
            raise InvalidInputError(f"{where}: 'data' is not a list of numbers") from None
        rows, cols = value.get("rows"), value.get("cols")
        if rows is not None and cols is not None:
            try:
                rows, cols = int(float(rows)), int(float(cols))
            except (TypeError, ValueError):
                raise InvalidInputError(f"{where}: rows / cols {rows!r} / {cols!r} are not numbers") from None
            if rows * cols != arr.size:
                raise InvalidInputError(f"{where}: rows x cols = {rows} x {cols} but 'data' has {arr.size} values")
            arr = arr.reshape(rows, cols)
        return arr
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InvalidInputError(f"{where}: not a matrix of numbers ({str(value)[:60]!r})") from None


def _parse(text: str, path: str):
    """The file as nested dicts / lists / scalars / ndarrays."""
    stripped = text.lstrip()
    if stripped.startswith("{"):
        try:
            return json.loads(text)
        except json.JSONDecodeError as exc:
            # FileStorage's JSON is plain JSON; let OpenCV try before giving up
            tree = _parse_cv2(path)
            if tree is None:
                raise InvalidInputError(f"intrinsics file {path!r}: not valid JSON ({exc})") from None
            return tree
    tree = _parse_cv2(path)
    if tree is not None:
        return tree
    try:
        return _MiniYaml(text).parse()
    except _YamlError as exc:
        raise InvalidInputError(f"intrinsics file {path!r}: does not parse as OpenCV FileStorage or "
                                f"camera_info YAML (line {exc.line}: {exc.why})") from None


def _parse_cv2(path: str):
    """The tree of a file cv2.FileStorage reads; None when it cannot (or without OpenCV)."""
    try:
        import cv2
    except ImportError:  # pragma: no cover
        return None
    try:
        fs = cv2.FileStorage(path, cv2.FILE_STORAGE_READ)
    except (cv2.error, SystemError):
        return None
    try:
        if not fs.isOpened():
            return None
        root = fs.root()
        if not root.isMap():
            return None
        return _node(root)
    except (cv2.error, SystemError):
        return None
    finally:
        fs.release()


def _node(node):
    """A cv2.FileNode as Python values; ``!!opencv-matrix`` nodes as ndarrays."""
    if node.isMap():
        keys = list(node.keys())
        if "type_id" in keys or {"rows", "cols", "dt", "data"} <= set(keys):
            m = node.mat()
            if m is not None:
                return np.asarray(m, dtype=float)
        return {k: _node(node.getNode(k)) for k in keys}
    if node.isSeq():
        return [_node(node.at(i)) for i in range(node.size())]
    if node.isInt():
        return int(node.real())
    if node.isReal():
        return float(node.real())
    if node.isString():
        return node.string()
    return None


class _YamlError(Exception):
    def __init__(self, line: int, why: str):
        super().__init__(f"line {line}: {why}")
        self.line, self.why = line, why


class _MiniYaml:
    """A reader for the block-style YAML of camera_info files.

    Mappings by indentation, ``key: value`` scalars, flow sequences ``[a, b, ...]`` (across
    lines), block sequences (``- value`` lines, at the key's indentation or deeper), comments,
    ``%`` directives, ``---``, and tags (``!!opencv-matrix``, which are dropped: such a mapping
    is read as ``{rows, cols, dt, data}``).  Not anchors, multi-line strings or flow mappings.
    """

    def __init__(self, text: str):
        self.lines = []
        for no, line in enumerate(text.splitlines(), 1):
            body = _strip_comment(line).rstrip()
            if not body.strip() or body.startswith("%") or body.strip() in ("---", "..."):
                continue
            if "\t" in body[: len(body) - len(body.lstrip())]:
                raise _YamlError(no, "tab in indentation")
            self.lines.append((no, len(body) - len(body.lstrip()), body.strip()))
        self.i = 0

    def parse(self):
        if not self.lines:
            raise _YamlError(1, "the file is empty")
        value = self._block(self.lines[0][1])
        if self.i < len(self.lines):
            no, _, body = self.lines[self.i]
            raise _YamlError(no, f"unexpected {body[:40]!r}")
        return value

    def _block(self, indent):
        no, ind, body = self.lines[self.i]
        if body.startswith("- ") or body == "-":
            return self._sequence(ind)
        return self._mapping(ind)

    def _mapping(self, indent):
        out = {}
        while self.i < len(self.lines):
            no, ind, body = self.lines[self.i]
            if ind < indent:
                break
            if ind > indent:
                raise _YamlError(no, "unexpected indentation")
            m = re.match(r"""^("[^"]*"|'[^']*'|[^:#]+?)\s*:(?:\s+(.*))?$""", body)
            if not m:
                raise _YamlError(no, f"expected 'key: value', got {body[:40]!r}")
            key = m.group(1).strip("\"'")
            rest = _strip_tag(m.group(2) or "")
            self.i += 1
            if key in out:
                raise _YamlError(no, f"key {key!r} appears twice")
            if rest:
                out[key] = self._inline(rest, no)
            elif self.i < len(self.lines) and (
                    self.lines[self.i][1] > indent or
                    (self.lines[self.i][1] == indent and self.lines[self.i][2].startswith("-"))):
                out[key] = self._block(self.lines[self.i][1])
            else:
                out[key] = None
        return out

    def _sequence(self, indent):
        out = []
        while self.i < len(self.lines):
            no, ind, body = self.lines[self.i]
            if ind != indent or not (body.startswith("- ") or body == "-"):
                if ind > indent:
                    raise _YamlError(no, "unexpected indentation in a list")
                break
            self.i += 1
            item = _strip_tag(body[1:].strip())
            if not item:
                raise _YamlError(no, "nested block lists are not supported")
            out.append(self._inline(item, no))
        return out

    def _inline(self, text, no):
        if text.startswith("["):
            # a flow sequence may run over several lines
            while text.count("[") > text.count("]"):
                if self.i >= len(self.lines):
                    raise _YamlError(no, "unterminated [ ... ]")
                text += " " + self.lines[self.i][2]
                self.i += 1
            if not text.endswith("]"):
                raise _YamlError(no, f"text after ']': {text[:40]!r}")
            inner = text[1:-1].strip()
            if "[" in inner or "{" in inner:
                raise _YamlError(no, "nested flow collections are not supported")
            return [] if not inner else [_scalar(s.strip()) for s in inner.split(",")]
        if text.startswith("{"):
            raise _YamlError(no, "flow mappings are not supported")
        return _scalar(text)


def _strip_comment(line: str) -> str:
    """The line without a trailing ``# comment`` (outside quotes)."""
    quote = None
    for k, ch in enumerate(line):
        if quote:
            if ch == quote:
                quote = None
        elif ch in "\"'":
            quote = ch
        elif ch == "#" and (k == 0 or line[k - 1].isspace()):
            return line[:k]
    return line


def _strip_tag(text: str) -> str:
    return re.sub(r"^!!?[\w:.-]+\s*", "", text.strip())


def _scalar(text: str):
    if len(text) >= 2 and text[0] == text[-1] and text[0] in "\"'":
        return text[1:-1]
    low = text.lower()
    if low in ("null", "~", ""):
        return None
    if low in (".nan", "nan"):
        return float("nan")
    if low in (".inf", "inf", "+.inf"):
        return float("inf")
    if low in ("-.inf", "-inf"):
        return float("-inf")
    try:
        return int(text)
    except ValueError:
        pass
    try:
        return float(text)
    except ValueError:
        return text


# ------------------------------------------------------------------------------ estimation
def estimate_intrinsics(detections, board, image_size=None, *, flags=0) -> Intrinsics:
    """``cv2.calibrateCamera`` on the usable detections.

    Parameters
    ----------
    detections : sequence of Detection
        Unusable views and views with fewer than 4 points or collinear points (partial
        ChArUco views) are skipped; ChArUco views use their ids.
    board : Board or str
    image_size : (int, int), optional
        ``(width, height)``; default the detections' (they must agree).
    flags : int
        ``cv2.calibrateCamera`` flags (``CALIB_RATIONAL_MODEL`` gives 8 coefficients,
        ``CALIB_THIN_PRISM_MODEL`` 12, ``CALIB_TILTED_MODEL`` 14; otherwise 5).

    Returns
    -------
    Intrinsics
        ``source = "estimated from N views"``, ``rms_px`` the overall reprojection RMS.

    Raises
    ------
    InvalidInputError
        With fewer than 3 usable views, or without an image size.
    """
    import cv2

    board = parse_board(board)
    P = board.object_points()
    obj, img, used = [], [], []
    sizes = set()
    for det in detections:
        if not det.ok:
            continue
        ids = np.asarray(det.ids, dtype=int)
        if len(ids) < 4:
            continue
        o = P[ids]
        if np.linalg.matrix_rank(o[:, :2] - o[:, :2].mean(axis=0), tol=1e-9 * board.square) < 2:
            continue  # a homography (OpenCV's initial guess) needs points off one line
        obj.append(o.reshape(-1, 1, 3).astype(np.float32))
        img.append(np.asarray(det.corners, dtype=np.float32).reshape(-1, 1, 2))
        used.append(det.index)
        if det.image_size is not None:
            sizes.add(tuple(det.image_size))
    if image_size is None:
        if len(sizes) != 1:
            raise InvalidInputError("image_size: not given, and the detections' sizes "
                                    f"{sorted(sizes) or 'unknown'} do not give one")
        image_size = sizes.pop()
    w, h = (int(v) for v in image_size)
    if len(obj) < 3:
        raise InvalidInputError(f"estimate_intrinsics: needs at least 3 usable views with 4 or more "
                                f"non-collinear points, got {len(obj)} (views {used})")
    rms, K, d, _, _ = cv2.calibrateCamera(obj, img, (w, h), None, None, flags=flags)
    d = np.asarray(d, dtype=float).ravel()
    out = as_intrinsics(K, d, image_size=(w, h), source=f"estimated from {len(obj)} views")
    out.rms_px = float(rms)
    return out
