"""Time-stamped pose streams and their interpolation.

A :class:`PoseStream` is what a robot controller, a tracker or a camera logs: strictly
increasing timestamps ``t (n,)`` in seconds on the logger's own clock and one rigid
transform ``T (n, 4, 4)`` per timestamp.  The stream knows nothing about what its
transforms mean (gripper2base, target2cam, cam2target): the caller says so where it
matters (:func:`axxb_cv.association.realign`'s ``eye_convention``).

Interpolation (:meth:`PoseStream.interpolate`) is SLERP for the rotation and linear for
the translation between the two samples around each query (the same rule as
``scipy.spatial.transform.Slerp`` with a linear translation, written on stored per-interval
rotation vectors so that a query costs one exponential), and never extrapolates: a query
outside the stream, or inside a *gap*, is marked invalid and its pose is NaN.  A gap is a
pair of consecutive samples further apart than ``max_gap`` seconds (by default 5 times the
median sampling period): dropped frames at a few times the period are bridged, a lost
track of a second is not.

Conventions
-----------
- Times are float64 seconds.  Absolute epoch times (``1.5e9``) keep a resolution of
  0.24 us in float64, far below any sampling period; every interval is computed as a
  difference of nearby times, so no precision is lost to the epoch.
- Transforms are ``(n, 4, 4)`` float64 with OpenCV's naming (``T_a2b`` maps a point
  from frame ``a`` to frame ``b``); quaternions inside are scalar-first ``(w, x, y, z)``.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import geometry as geo
from ._validation import as_transform_batch
from .errors import InvalidInputError
from ._robust_stats import median

__all__ = ["PoseStream", "DEFAULT_GAP_FACTOR", "EYE_CONVENTIONS", "check_eye_convention", "eye_to_target2cam"]

#: ``max_gap`` defaults to this many median sampling periods.
DEFAULT_GAP_FACTOR = 5.0


def _continuous(q: np.ndarray) -> np.ndarray:
    """Flip quaternion signs so that neighbours lie in the same hemisphere.

    SLERP between ``q`` and ``-q'`` would take the long way round.  Each flip toggles the
    sign of every later quaternion relative to its predecessor, hence the cumulative product.
    """
    s = np.ones(len(q))
    s[1:] = np.where(np.einsum("ij,ij->i", q[:-1], q[1:]) < 0.0, -1.0, 1.0)
    return q * np.cumprod(s)[:, None]


def _quat_mul_exp(q, r, u):
    """``q * exp_q(u r)`` for unit quaternions ``q (m, 4)``, rotation vectors ``r (m, 3)``, ``u (m,)``.

    The SLERP kernel, written on columns: ``exp_q(v) = (cos(|v|/2), sin(|v|/2) v / |v|)`` with
    the series of ``sin(x/2)/x`` below 1e-4 rad (where its relative error is 1e-18).
    """
    v = r * u[:, None]
    a = np.sqrt(np.einsum("ij,ij->i", v, v))
    half = 0.5 * a
    small = a < 1e-4
    k = np.where(small, 0.5 - a * a / 48.0, np.sin(half) / np.where(small, 1.0, a))
    bw = np.cos(half)
    bx, by, bz = k * v[:, 0], k * v[:, 1], k * v[:, 2]
    aw, ax, ay, az = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    out = np.empty_like(q)
    out[:, 0] = aw * bw - ax * bx - ay * by - az * bz
    out[:, 1] = aw * bx + ax * bw + ay * bz - az * by
    out[:, 2] = aw * by - ax * bz + ay * bw + az * bx
    out[:, 3] = aw * bz + ax * by - ay * bx + az * bw
    return out


@dataclass(eq=False)
class PoseStream:
    """A time-stamped sequence of rigid transforms on one clock.

    Parameters
    ----------
    t : array_like, shape (n,)
        Timestamps in seconds, finite and strictly increasing, ``n >= 2``.
    T : array_like, shape (n, 4, 4)
        One rigid transform per timestamp (any length unit).  Validated with
        :func:`axxb_cv._validation.as_transform_batch`: rotation blocks orthonormal to
        1e-6 (projected onto SO(3) beyond 1e-12), bottom rows ``[0, 0, 0, 1]``.
    max_gap : float, optional
        Consecutive samples further apart than this (seconds) delimit a gap, across
        which nothing is interpolated.  Default: ``DEFAULT_GAP_FACTOR`` (5) times the
        median sampling period.
    name : str
        What the stream is ("hand", "eye", a file name), used in error messages.

    Attributes
    ----------
    t : ndarray, shape (n,)
    T : ndarray, shape (n, 4, 4)
    max_gap : float
        The resolved gap threshold in seconds.
    name : str

    Raises
    ------
    InvalidInputError
        Fewer than 2 samples, mismatched lengths, non-finite or non-increasing
        timestamps (naming the first bad index), invalid transforms, a non-positive
        ``max_gap``.

    Examples
    --------
    >>> s = PoseStream(t, T)                       # doctest: +SKIP
    >>> T_q, valid = s.interpolate([0.05, 0.5])    # doctest: +SKIP
    """

    t: np.ndarray
    T: np.ndarray
    max_gap: float | None = None
    name: str = "stream"
    _cache: dict = field(default_factory=dict, init=False, repr=False)

    def __post_init__(self):
        self._validate(check_T=True)

    def _validate(self, check_T: bool):
        name = self.name
        t = np.asarray(self.t, dtype=np.float64)
        if t.ndim != 1:
            raise InvalidInputError(f"{name}.t has shape {t.shape}; expected (n,) timestamps in seconds")
        if len(t) < 2:
            raise InvalidInputError(f"{name}: {len(t)} sample(s); a stream needs at least 2 to interpolate")
        bad = np.flatnonzero(~np.isfinite(t))
        if bad.size:
            raise InvalidInputError(f"{name}.t[{bad[0]}] = {t[bad[0]]}; timestamps must be finite")
        dt = np.diff(t)
        bad = np.flatnonzero(dt <= 0.0)
        if bad.size:
            k = int(bad[0]) + 1
            raise InvalidInputError(
                f"{name}.t[{k}] = {float(t[k])!r} is not after {name}.t[{k - 1}] = {float(t[k - 1])!r}; "
                "timestamps must strictly increase"
            )
        T = as_transform_batch(self.T, f"{name}.T") if check_T else self.T
        if len(T) != len(t):
            raise InvalidInputError(f"{name}: {len(t)} timestamps but {len(T)} transforms; expected one per timestamp")
        if self.max_gap is None:
            max_gap = DEFAULT_GAP_FACTOR * median(dt)
        else:
            max_gap = float(self.max_gap)
            if not (np.isfinite(max_gap) and max_gap > 0.0):
                raise InvalidInputError(f"{name}: max_gap={self.max_gap!r}; expected a positive number of seconds")
        self.t = t
        self.T = T
        self.max_gap = max_gap

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_arrays(cls, t, positions, quaternions_wxyz, *, max_gap=None, name="stream") -> "PoseStream":
        """A stream from positions ``(n, 3)`` and scalar-first quaternions ``(n, 4)``.

        The quaternions need not be unit: they are normalised (zero ones raise).
        """
        q = np.asarray(quaternions_wxyz, dtype=np.float64)
        p = np.asarray(positions, dtype=np.float64)
        if q.ndim != 2 or q.shape[1] != 4:
            raise InvalidInputError(f"{name}: quaternions have shape {q.shape}; expected (n, 4) (w, x, y, z)")
        if p.ndim != 2 or p.shape[1] != 3:
            raise InvalidInputError(f"{name}: positions have shape {p.shape}; expected (n, 3)")
        norm = np.linalg.norm(q, axis=1)
        bad = np.flatnonzero(~(norm > 1e-12))
        if bad.size:
            raise InvalidInputError(f"{name}: quaternion {bad[0]} has norm {norm[bad[0]]:.3g}; it is not a rotation")
        q = q / norm[:, None]
        if not np.all(np.isfinite(q)) or not np.all(np.isfinite(p)):
            raise InvalidInputError(f"{name}: positions and quaternions must be finite")
        if len(q) != len(p):
            raise InvalidInputError(f"{name}: {len(p)} positions but {len(q)} quaternions")
        # Rotations from normalised quaternions are exact: no need to re-validate them.
        T = geo.make_transform(geo.matrix_from_quat(q), p)
        return cls._trusted(np.asarray(t, dtype=np.float64), T, max_gap=max_gap, name=name, quaternions=q)

    @classmethod
    def _trusted(cls, t, T, *, max_gap, name, quaternions=None) -> "PoseStream":
        """A stream from arrays this package built itself: only ``t`` and ``max_gap`` are checked.

        ``T`` must hold exact rotations (built from normalised quaternions, say); skipping
        :func:`as_transform_batch` saves a pass over every pose of a long recording.
        ``quaternions`` (scalar-first, matching ``T``) pre-fill the quaternion cache.
        """
        self = cls.__new__(cls)
        self.t, self.T, self.max_gap, self.name, self._cache = t, T, max_gap, name, {}
        self._validate(check_T=False)
        if quaternions is not None:
            self._cache["q"] = _continuous(np.asarray(quaternions, dtype=np.float64))
        return self

    def _derived(self, t=None, T=None) -> "PoseStream":
        return PoseStream._trusted(self.t if t is None else t, self.T if T is None else T,
                                   max_gap=self.max_gap, name=self.name)

    def inverted(self) -> "PoseStream":
        """The same stream with every transform inverted (``a2b`` becomes ``b2a``)."""
        return self._derived(T=geo.se3_inverse(self.T))

    def shifted(self, dt: float) -> "PoseStream":
        """The same poses with timestamps ``t + dt`` (seconds)."""
        return self._derived(t=self.t + float(dt))

    def slice(self, t_start: float, t_stop: float) -> "PoseStream":
        """The samples with ``t_start <= t <= t_stop`` (seconds, this stream's clock).

        Raises
        ------
        InvalidInputError
            When fewer than 2 samples fall inside.
        """
        lo = int(np.searchsorted(self.t, t_start, side="left"))
        hi = int(np.searchsorted(self.t, t_stop, side="right"))
        if hi - lo < 2:
            raise InvalidInputError(
                f"{self.name}.slice({t_start!r}, {t_stop!r}) holds {max(hi - lo, 0)} sample(s); "
                f"the stream spans [{self.t[0]!r}, {self.t[-1]!r}] and a stream needs at least 2"
            )
        return self._derived(t=self.t[lo:hi], T=self.T[lo:hi])

    def __len__(self) -> int:
        return len(self.t)

    def __repr__(self) -> str:
        return (f"PoseStream(name={self.name!r}, n={len(self)}, t=[{self.t[0]:.6f}, {self.t[-1]:.6f}] s, "
                f"rate={self.rate:.4g} Hz, gaps={len(self.gaps)}, max_gap={self.max_gap:.4g} s)")

    # ------------------------------------------------------------------ properties
    @property
    def start(self) -> float:
        return float(self.t[0])

    @property
    def end(self) -> float:
        return float(self.t[-1])

    @property
    def duration(self) -> float:
        """``t[-1] - t[0]`` in seconds."""
        return float(self.t[-1] - self.t[0])

    @property
    def period(self) -> float:
        """Median sampling period in seconds (robust to dropped samples and gaps)."""
        if "period" not in self._cache:
            self._cache["period"] = median(np.diff(self.t))
        return self._cache["period"]

    @property
    def rate(self) -> float:
        """``1 / period`` in Hz."""
        return 1.0 / self.period

    @property
    def gaps(self) -> np.ndarray:
        """``(k, 2)`` array of ``[t_i, t_{i+1}]`` for consecutive samples more than ``max_gap`` apart."""
        if "gaps" not in self._cache:
            k = np.flatnonzero(np.diff(self.t) > self.max_gap)
            self._cache["gaps"] = np.stack([self.t[k], self.t[k + 1]], axis=1)
        return self._cache["gaps"]

    @property
    def positions(self) -> np.ndarray:
        """Translations ``(n, 3)``."""
        return self.T[:, :3, 3]

    @property
    def quaternions(self) -> np.ndarray:
        """Unit quaternions ``(n, 4)`` ``(w, x, y, z)``, signs chosen continuous (``q_i . q_{i+1} >= 0``)."""
        if "q" not in self._cache:
            self._cache["q"] = _continuous(geo.quat_from_matrix(self.T[:, :3, :3]))
        return self._cache["q"]

    def _interval_rotvecs(self) -> np.ndarray:
        """``log(conj(q_i) q_{i+1})``, ``(n - 1, 3)``: the body-frame rotation of each interval."""
        if "r" not in self._cache:
            q = self.quaternions
            self._cache["r"] = geo.quat_to_rotvec(geo.quat_multiply(geo.quat_conjugate(q[:-1]), q[1:]))
        return self._cache["r"]

    # ------------------------------------------------------------------ queries
    def valid_at(self, t_query, *, margin: float = 0.0) -> np.ndarray:
        """Where the stream can be interpolated: a boolean mask over ``t_query``.

        Parameters
        ----------
        t_query : array_like, shape (m,)
            Times in seconds on this stream's clock.
        margin : float
            Seconds of clearance required: a query is valid when ``[t - margin,
            t + margin]`` lies inside ``[t[0], t[-1]]`` and overlaps no gap.

        Returns
        -------
        ndarray of bool, shape (m,)
        """
        tq = np.asarray(t_query, dtype=np.float64)
        margin = float(margin)
        if margin < 0 or not np.isfinite(margin):
            raise InvalidInputError(f"margin={margin!r}; expected a non-negative number of seconds")
        ok = np.isfinite(tq) & (tq - margin >= self.t[0]) & (tq + margin <= self.t[-1])
        gaps = self.gaps
        if len(gaps):
            # Gaps are disjoint and sorted: the only candidate to overlap [tq - m, tq + m]
            # is the first gap ending after tq - m.
            k = np.searchsorted(gaps[:, 1], tq - margin, side="right")
            has = k < len(gaps)
            kk = np.minimum(k, len(gaps) - 1)
            ok &= ~(has & (gaps[kk, 0] < tq + margin))
        return ok

    def _interpolate_qp(self, t_query, margin: float = 0.0):
        """Quaternions ``(m, 4)``, positions ``(m, 3)`` and the validity mask at ``t_query``.

        Invalid queries get NaN.  The hot path of the time-offset refinement: no 4x4
        matrices are formed.
        """
        tq = np.asarray(t_query, dtype=np.float64)
        valid = self.valid_at(tq, margin=margin)
        t, n = self.t, len(self.t)
        k = np.clip(np.searchsorted(t, tq, side="right") - 1, 0, n - 2)
        u = (tq - t[k]) / (t[k + 1] - t[k])
        u = np.where(valid, u, np.nan)
        q = _quat_mul_exp(self.quaternions[k], self._interval_rotvecs()[k], u)
        p = self.positions
        pos = p[k] + u[:, None] * (p[k + 1] - p[k])
        return q, pos, valid

    def interpolate(self, t_query, *, margin: float = 0.0):
        """Poses at arbitrary times, without extrapolation.

        Parameters
        ----------
        t_query : array_like, shape (m,)
            Times in seconds on this stream's clock, in any order.
        margin : float
            Clearance in seconds from the stream's ends and from gaps (see
            :meth:`valid_at`); 0 accepts every query inside the stream and outside gaps.

        Returns
        -------
        T : ndarray, shape (m, 4, 4)
            Between samples ``i`` and ``i + 1`` with ``u = (t - t_i) / (t_{i+1} - t_i)``:
            rotation ``R_i exp(u log(R_i^T R_{i+1}))`` (SLERP, constant angular velocity in
            the body frame) and translation ``(1 - u) p_i + u p_{i+1}``.  NaN where
            ``valid`` is False.
        valid : ndarray of bool, shape (m,)
            False outside ``[t[0], t[-1]]`` (no extrapolation) and inside gaps ("gaps
            stay gaps").
        """
        tq = np.asarray(t_query, dtype=np.float64)
        if tq.ndim != 1:
            raise InvalidInputError(f"t_query has shape {tq.shape}; expected (m,) times in seconds")
        q, p, valid = self._interpolate_qp(tq, margin)
        T = np.full((len(tq), 4, 4), np.nan)
        if valid.any():
            T[valid] = geo.make_transform(geo.matrix_from_quat(q[valid]), p[valid])
        return T, valid


#: What an eye stream holds: the target's pose in the camera frame (target2cam, what
#: ``cv2.solvePnP`` returns) or the camera's pose in the target frame.
EYE_CONVENTIONS = ("target2cam", "cam2target")


def check_eye_convention(eye_convention) -> None:
    """Raise :class:`InvalidInputError` unless ``eye_convention`` is one of :data:`EYE_CONVENTIONS`."""
    if eye_convention not in EYE_CONVENTIONS:
        raise InvalidInputError(f"eye_convention={eye_convention!r}; expected one of {EYE_CONVENTIONS}")


def eye_to_target2cam(T_eye: np.ndarray, eye_convention: str) -> np.ndarray:
    """Eye poses ``(m, 4, 4)`` as target2cam, from ``eye_convention``."""
    check_eye_convention(eye_convention)
    return T_eye if eye_convention == "target2cam" else geo.se3_inverse(T_eye)
