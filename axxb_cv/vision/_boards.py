"""Calibration targets: chessboards, ChArUco boards and asymmetric circle grids.

A :class:`Board` knows its feature points in its own frame (the *target* frame: the board's
plane is ``z = 0``, lengths in the robot poses' unit) and how OpenCV numbers them, so that a
detection is a list of ``(id, pixel)`` with ``id`` indexing :meth:`Board.object_points`.

Spec strings, shared by Python and the ``axxb-calibrate`` command:

- ``chessboard:COLSxROWS:SQUARE[:markers]``: ``COLS x ROWS`` *inner* corners (OpenCV's
  ``patternSize``), squares of side ``SQUARE``; ``markers`` for a board whose three circle
  markers fix the origin (``cv2.findChessboardCornersSB`` with ``CALIB_CB_MARKER``).
- ``charuco:SXxSY:SQUARE:MARKER:DICT``: ``SX x SY`` squares, square side ``SQUARE``, ArUco
  marker side ``MARKER``, a predefined dictionary such as ``DICT_5X5_100``.
- ``circles:COLSxROWS:SPACING``: an asymmetric circle grid of ``COLS x ROWS`` circles
  (OpenCV's ``patternSize``), circle ``(i, j)`` (row ``i``, column ``j``) at
  ``((2 j + i mod 2) SPACING, i SPACING)``: ``SPACING`` is OpenCV's ``squareSize`` for this
  pattern, half the distance between neighbouring circles of one row.
"""
from __future__ import annotations

import difflib
import re
from dataclasses import dataclass

import numpy as np

from ..errors import InvalidInputError

__all__ = ["Board", "parse_board", "BOARD_FORMS"]

#: The accepted forms of a board spec, for messages.
BOARD_FORMS = (
    "chessboard:COLSxROWS:SQUARE[:markers]",
    "charuco:SXxSY:SQUARE:MARKER:DICT",
    "circles:COLSxROWS:SPACING",
)
_EXAMPLES = ("chessboard:9x6:0.025", "chessboard:14x9:20:markers",
             "charuco:7x5:0.04:0.03:DICT_5X5_100", "circles:4x11:0.02")
_KINDS = ("chessboard", "charuco", "circles")


@dataclass(frozen=True)
class Board:
    """A planar calibration target.

    Parameters
    ----------
    kind : {"chessboard", "charuco", "circles"}
    cols, rows : int
        Chessboard and circle grid: points per row and rows (OpenCV's ``patternSize``).
        ChArUco: squares along x and y.
    square : float
        Square side (chessboard, ChArUco) or the circle grid's spacing; robot length unit.
    marker : float, optional
        ChArUco marker side (same unit).
    dictionary : str, optional
        ChArUco: the name of a predefined ArUco dictionary (``"DICT_5X5_100"``).
    markers : bool
        Chessboard: the board carries circle markers that fix its origin.
    """

    kind: str
    cols: int
    rows: int
    square: float
    marker: float | None = None
    dictionary: str | None = None
    markers: bool = False

    def __post_init__(self):
        if self.kind not in _KINDS:
            raise InvalidInputError(f"board kind {self.kind!r}; expected one of {_KINDS}")
        if int(self.cols) < 2 or int(self.rows) < 2:
            raise InvalidInputError(
                f"board {self.kind}: needs at least 2 x 2, got {self.cols} x {self.rows}")
        if not np.isfinite(self.square) or self.square <= 0:
            raise InvalidInputError(f"board {self.spec}: the square size must be positive, got {self.square}")
        if self.kind == "charuco":
            if self.marker is None or not (0 < self.marker < self.square):
                raise InvalidInputError(
                    f"board {self.spec}: the marker side must be positive and smaller than the "
                    f"square ({self.square}), got {self.marker}")
            if self.dictionary is None:
                raise InvalidInputError(f"board {self.spec}: a ChArUco board needs a dictionary")

    # -- geometry -------------------------------------------------------------------------
    @property
    def n_points(self) -> int:
        """Number of feature points (inner corners, ChArUco corners or circles)."""
        if self.kind == "charuco":
            return (self.cols - 1) * (self.rows - 1)
        return self.cols * self.rows

    @property
    def point_grid(self) -> tuple[int, int]:
        """``(per_row, rows)`` of the feature points in OpenCV's order (row after row)."""
        if self.kind == "charuco":
            return self.cols - 1, self.rows - 1
        return self.cols, self.rows

    def object_points(self) -> np.ndarray:
        """The feature points in the target frame, shape ``(n_points, 3)``, float64, ``z = 0``.

        In OpenCV's order: chessboard corners row after row from ``(0, 0)`` in steps of
        ``square``; ChArUco corners as ``CharucoBoard.getChessboardCorners`` (from
        ``(square, square)``); circles at ``((2 j + i mod 2) s, i s)``.
        """
        per_row, rows = self.point_grid
        j, i = np.meshgrid(np.arange(per_row), np.arange(rows))
        j, i = j.ravel().astype(float), i.ravel().astype(float)
        s = float(self.square)
        if self.kind == "chessboard":
            x, y = j * s, i * s
        elif self.kind == "charuco":
            x, y = (j + 1) * s, (i + 1) * s
        else:
            x, y = (2 * j + i % 2) * s, i * s
        return np.stack([x, y, np.zeros_like(x)], axis=1)

    def shape_basis(self, points: np.ndarray) -> np.ndarray:
        """The board-shape model's basis at ``points`` (m, 2 or 3), shape ``(m, 3)``.

        A printed board bends: its surface is ``z = sum_k c_k b_k(x, y)`` with
        ``b = (u^2, w^2, u w)``, ``u = (x - x_c) / h_x``, ``w = (y - y_c) / h_y`` the point's
        coordinates about the centre of the feature points, divided by their half extents.
        So ``c_0`` is the sag (length unit) between the centre and the middle of the edges
        along x, ``c_1`` the same along y, ``c_2`` a twist.  The renderer and the
        refinement share this one definition.
        """
        points = np.asarray(points, dtype=float)
        grid = self.object_points()
        lo, hi = grid[:, :2].min(axis=0), grid[:, :2].max(axis=0)
        centre, half = (lo + hi) / 2, (hi - lo) / 2
        u = (points[:, 0] - centre[0]) / half[0]
        w = (points[:, 1] - centre[1]) / half[1]
        return np.stack([u * u, w * w, u * w], axis=1)

    @property
    def extent(self) -> tuple[float, float]:
        """Width and height of the printed pattern (squares or circle field), same unit."""
        s = float(self.square)
        if self.kind == "chessboard":
            return (self.cols + 1) * s, (self.rows + 1) * s
        if self.kind == "charuco":
            return self.cols * s, self.rows * s
        return (2 * self.cols - 1) * s, (self.rows - 1) * s

    @property
    def symmetric(self) -> bool:
        """Whether a detector can number the points in two ways (a half-turn of the board).

        A plain chessboard whose inner corners are both even or both odd in number looks the
        same turned by 180 deg: its corner order can flip from view to view.  Marker
        chessboards, ChArUco boards and asymmetric circle grids fix their order.
        """
        return self.kind == "chessboard" and not self.markers

    @property
    def min_points(self) -> int:
        """Fewest detected points a view needs to be used (partial ChArUco views)."""
        return self.n_points if self.kind != "charuco" else min(self.n_points, 6)

    # -- the spec string ----------------------------------------------------------------
    @property
    def spec(self) -> str:
        """The spec string this board parses from."""
        size = f"{self.cols}x{self.rows}"
        if self.kind == "chessboard":
            return f"chessboard:{size}:{self.square:g}" + (":markers" if self.markers else "")
        if self.kind == "charuco":
            return f"charuco:{size}:{self.square:g}:{self.marker:g}:{self.dictionary}"
        return f"circles:{size}:{self.square:g}"

    def __str__(self) -> str:
        return self.spec


def parse_board(spec: "str | Board") -> Board:
    """A :class:`Board` from its spec string (see the module), or the board itself.

    Raises
    ------
    InvalidInputError
        For a spec that does not parse, naming the accepted forms and the nearest one.
    """
    if isinstance(spec, Board):
        return spec
    if not isinstance(spec, str):
        raise InvalidInputError(f"board: expected a Board or a spec string such as "
                                f"{_EXAMPLES[0]!r}, got {type(spec).__name__}")
    parts = [p.strip() for p in spec.strip().split(":")]
    kind = parts[0].lower()
    if kind not in _KINDS:
        near = difflib.get_close_matches(kind, _KINDS, n=1, cutoff=0.4)
        raise _spec_error(spec, f"unknown kind {parts[0]!r}"
                          + (f" (did you mean {near[0]!r}?)" if near else ""), near[0] if near else None)
    form = BOARD_FORMS[_KINDS.index(kind)]
    size = _size(parts[1] if len(parts) > 1 else "", spec, kind)
    if kind == "chessboard":
        if len(parts) not in (3, 4) or (len(parts) == 4 and parts[3].lower() != "markers"):
            raise _spec_error(spec, f"expected {form}", kind)
        return Board("chessboard", *size, _length(parts[2], "SQUARE", spec, kind),
                     markers=len(parts) == 4)
    if kind == "circles":
        if len(parts) != 3:
            raise _spec_error(spec, f"expected {form}", kind)
        return Board("circles", *size, _length(parts[2], "SPACING", spec, kind))
    if len(parts) != 5:
        raise _spec_error(spec, f"expected {form}", kind)
    square = _length(parts[2], "SQUARE", spec, kind)
    marker = _length(parts[3], "MARKER", spec, kind)
    name = parts[4].upper()
    known = _aruco_dictionaries()
    if known is not None and name not in known:
        near = difflib.get_close_matches(name, known, n=3, cutoff=0.5)
        raise _spec_error(spec, f"unknown ArUco dictionary {parts[4]!r}"
                          + (f"; nearest: {', '.join(near)}" if near else ""), kind)
    if not marker < square:
        raise _spec_error(spec, f"the marker side ({marker:g}) must be smaller than the square ({square:g})", kind)
    return Board("charuco", *size, square, marker=marker, dictionary=name)


def _aruco_dictionaries() -> list[str] | None:
    """The predefined ArUco dictionary names of the installed OpenCV (None without OpenCV)."""
    try:
        import cv2
    except ImportError:
        return None
    return sorted(n for n in dir(cv2.aruco) if n.startswith("DICT_") and not n.endswith("_"))


def _size(text: str, spec: str, kind: str) -> tuple[int, int]:
    m = re.fullmatch(r"\s*(\d+)\s*[xX*]\s*(\d+)\s*", text)
    if m is None:
        raise _spec_error(spec, f"the size {text!r} is not COLSxROWS (two whole numbers, e.g. 9x6)", kind)
    return int(m.group(1)), int(m.group(2))


def _length(text: str, what: str, spec: str, kind: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not np.isfinite(value) or value <= 0:
        raise _spec_error(spec, f"{what} {text!r} is not a positive number", kind)
    return value


def _spec_error(spec: str, why: str, kind: str | None) -> InvalidInputError:
    forms = [BOARD_FORMS[_KINDS.index(kind)]] if kind in _KINDS else list(BOARD_FORMS)
    example = [e for e in _EXAMPLES if kind is None or e.startswith(kind)]
    return InvalidInputError(
        f"board spec {spec!r} does not parse: {why}; expected {' or '.join(forms)}"
        f" (e.g. {', '.join(example or _EXAMPLES)})")
