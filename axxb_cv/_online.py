"""Online hand-eye calibration: X refined as motions arrive.

Two estimators behind one class, :class:`OnlineHandEye`:

``"gradient"``
    Ackerman, Cheng, Boctor & Chirikjian, "Online ultrasound sensor calibration using
    gradient descent on the Euclidean group", ICRA 2014 (the review, section 3.7, eqs. 42-46):
    X follows the right-invariant gradient of ``C(X) = sum ||A_i X - X B_i||_F^2`` on SE(3).
``"kalman"``
    The Kronecker linear model of Andreff, Horaud & Espiau (the review, section 3.5, eq. 29) as a
    ``filterpy.kalman.KalmanFilter`` on the state ``[vec(R_X); t_X]``; the review notes that
    the Kronecker method is the other one of its methods that works on-line.

Conventions (the README's): motions satisfy ``A_i X = X B_i``; for eye-in-hand
``A_ij = inv(G_j) G_i`` (gripper2base ``G``), ``B_ij = C_j inv(C_i)`` (target2cam ``C``) and
``X`` is cam2gripper.  ``vec`` stacks columns, as in the review's eq. 29.  Lengths are in the
user's unit; internally they are divided by a length scale so that the answer does not
depend on the unit.
"""
from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike
from sklearn.base import BaseEstimator

from . import geometry as geo
from ._validation import as_transform_batch, check_pose_count
from ._optional_dependencies import require_extra
from .errors import DegenerateMotionError, InvalidInputError
from .geometry import unvec, vec
from .solvers._descent import (
    TETRAHEDRAL_STARTS,
    MotionMoments,
    best_of,
    check_positive_options,
    descend,
)

__all__ = ["OnlineHandEye"]

_METHODS = ("gradient", "kalman")
_GRADIENT_DEFAULTS = {"iterations": 50, "tolerance": 1e-10, "step": 1.0, "translation_weight": 1.0}
_KALMAN_DEFAULTS = {"rotation_noise": 1e-2, "translation_noise": None, "process_noise": 0.0,
                    "initial_covariance": 1e4}
# Eigenvalues of a batch's information matrix below this fraction of the largest carry no
# information beyond rounding; the equivalent measurement leaves those directions out.
_INFORMATION_RANK_TOL = 1e-14


def _motion_batch(value, name) -> np.ndarray:
    """One motion (4, 4) or a batch (m, 4, 4), validated, as (m, 4, 4) float64."""
    try:
        one = np.shape(value) == (4, 4)
    except ValueError:  # ragged nested lists: as_transform_batch names the problem
        one = False
    return as_transform_batch(np.asarray(value)[None] if one else value, name)


class OnlineHandEye(BaseEstimator):
    """Hand-eye calibration ``A_i X = X B_i`` updated one motion (or one batch) at a time.

    Parameters
    ----------
    method : {"gradient", "kalman"}, default "gradient"
        ``"gradient"``: gradient descent on SE(3) (Ackerman et al. 2014; the review, section 3.7).
        ``"kalman"``: a Kalman filter on the Kronecker linear model (the review's eq. 29).
    X0 : array_like, shape (4, 4), optional
        Initial estimate of X (input length unit).  Gradient: the start of the descent.
        Kalman: the prior mean of the state.  Without it, :attr:`X` is only available once
        the motions determine X (see :attr:`X`).
    length_scale : float, optional
        The length (input unit) by which translations are divided.  By default a running
        scale: the RMS over the motions seen so far of ``sqrt((|t_A|^2 + |t_B|^2) / 2)``,
        the definition the batch solvers use, recomputed at every update.  Either way
        the answer is the same, up to rounding, in metres or millimetres (the same rotation
        and 1000x the translation).  Fix it when the weighting of translation against
        rotation residuals must not drift as data arrive.  If no motion has translated yet,
        the running scale falls back to ``|t| of X0``, else 1.
    iterations : int, default 50
        Gradient only: the most descent iterations per :meth:`update`.  The descent stops
        earlier when the gradient norm falls to `tolerance`.
    tolerance : float, default 1e-10
        Gradient only: on the norm of the gradient (the review's eq. 43) of the *mean* cost in
        normalised units.
    step : float, default 1.0
        Gradient only: the first trial step of the Armijo line search (normalised units);
        later updates start from the last accepted Barzilai-Borwein step.
    translation_weight : float, default 1.0
        Gradient only: weight of the translation residuals against the rotation residuals,
        both dimensionless after normalisation (1: the Frobenius norm of ``A X - X B``).
    rotation_noise : float, default 1e-2
        Kalman only: the standard deviation of each of the nine rotation rows of review
        eq. 29 (entries of ``R_X - R_A R_X R_B^T``), dimensionless.
    translation_noise : float, optional
        Kalman only: the standard deviation of each of the three translation rows
        (``t_A - R_X t_B - (I - R_A) t_X``), in the *input* length unit.  By default
        ``rotation_noise`` times the length scale: the rows weigh equally in normalised
        units, which makes a single batch update Andreff's least squares (eq. 29).
    process_noise : float, default 0.0
        Kalman only: the standard deviation of the random walk of each state entry per
        motion, in normalised units (a drifting X; 0 is a constant X, recursive least
        squares).
    initial_covariance : float, default 1e4
        Kalman only: the prior variance of each state entry, normalised units (entries of
        ``R_X`` are in [-1, 1], of ``t_X / length_scale`` of order 1: 1e4 is vague).
    random_state : None, int or numpy.random.Generator
        Neither estimator draws random numbers; accepted for the uniform signature of the
        library's APIs.

    Attributes
    ----------
    X, X_ : ndarray, shape (4, 4)
        The current estimate (see :attr:`X`).
    n_updates_ : int
        Number of :meth:`update` calls.
    n_motions_ : int
        Number of motions given so far.
    n_iterations_ : int
        Gradient: total descent iterations so far (0 for Kalman).
    gradient_norm_ : float
        Gradient: the gradient norm after the last update (NaN before the first descent).
    kalman_filter_ : filterpy.kalman.KalmanFilter or None
        Kalman: the filter (state ``[vec(R_X); t_X / length_scale]``, normalised units).
    options_ : dict
        The method's options with their defaults filled in.

    Notes
    -----
    The same state is readable without the trailing underscore (``n_updates``, ...,
    ``kf`` for the filter).  The class follows scikit-learn's estimator contract:
    ``__init__`` only stores its arguments, which are checked at the first :meth:`update`;
    ``get_params``, ``set_params``, ``repr`` and ``sklearn.base.clone`` are scikit-learn's
    (:class:`sklearn.base.BaseEstimator`).

    *Gradient.*  The cost is the review's eq. 46 with the squared Frobenius norm (smooth, and a
    quadratic in X's entries), over *all* motions seen so far, kept as running sufficient
    statistics (:class:`axxb_cv.solvers._descent.MotionMoments`): an update costs O(m) for
    its m new motions, and every gradient step afterwards O(1), however long the recording.
    Each update runs up to ``iterations`` steps ``X <- X exp(-alpha hat(grad))`` (eqs. 44-45)
    with the right Lie derivative (eqs. 42-43) and an Armijo line search, so every step
    lowers the cost and the descent converges from a start far from X, as long as it lies
    in the basin of the global minimum.  Without ``X0``, the first update at
    which the motions determine X runs the descent from the twelve rotations of the
    tetrahedral group at once and keeps the lowest cost (as
    :func:`~axxb_cv.solvers._gradient.solve_gradient` does; the cost has local minima half a
    turn from the global one).

    *Kalman.*  State ``x = [vec(R_X); t_X / L]`` (12), ``F = I``, process noise
    ``Q = process_noise^2 I`` per motion; each motion is the measurement ``z = [0_9; t_A / L]``
    of ``H = [[I9 - R_B (x) R_A, 0], [(t_B / L)^T (x) I3, I3 - R_A]]`` (the review's eq. 29; ``vec``
    stacks columns) with noise ``diag(rotation_noise^2 I9, (translation_noise / L)^2 I3)``.
    A batch of m motions is one information-form update: the sums ``J = sum H^T R^-1 H`` and
    ``h = sum H^T R^-1 z`` (the same moments as the gradient cost) are passed to filterpy's
    ``KalmanFilter.update`` as a single equivalent measurement ``H' = diag(sqrt(l)) U^T``,
    ``z' = diag(1/sqrt(l)) U^T h``, ``R' = I`` with ``J = U diag(l) U^T``, which has the same
    ``H'^T R'^-1 H'`` and ``H'^T R'^-1 z'``: exactly the m sequential updates when there is no
    process noise and the length scale is fixed (the filter's predict adds ``m Q`` once
    before the batch otherwise, and a running scale is updated per batch, not per motion).  When
    the running length scale changes, the translation entries of the state and covariance
    are rescaled to the new unit.  :attr:`X` is the state's rotation block projected onto
    SO(3) and its translation.
    """

    def __init__(self, method="gradient", *, X0=None, length_scale=None, iterations=None,
                 tolerance=None, step=None, translation_weight=None, rotation_noise=None,
                 translation_noise=None, process_noise=None, initial_covariance=None,
                 random_state=None):
        # scikit-learn's contract: __init__ only stores; the parameters are checked, and the
        # state made, on the first update (or by get_params/set_params users at any time).
        self.method = method
        self.X0 = X0
        self.length_scale = length_scale
        self.iterations = iterations
        self.tolerance = tolerance
        self.step = step
        self.translation_weight = translation_weight
        self.rotation_noise = rotation_noise
        self.translation_noise = translation_noise
        self.process_noise = process_noise
        self.initial_covariance = initial_covariance
        self.random_state = random_state

    def _start(self):
        """Check the parameters and make the empty state (the first ``update``, or ``X``)."""
        method = self.method
        if method not in _METHODS:
            raise InvalidInputError(f"method={method!r}; expected one of {_METHODS}")
        given = {"iterations": self.iterations, "tolerance": self.tolerance, "step": self.step,
                 "translation_weight": self.translation_weight, "rotation_noise": self.rotation_noise,
                 "translation_noise": self.translation_noise, "process_noise": self.process_noise,
                 "initial_covariance": self.initial_covariance}
        own, other = ((_GRADIENT_DEFAULTS, _KALMAN_DEFAULTS) if method == "gradient"
                      else (_KALMAN_DEFAULTS, _GRADIENT_DEFAULTS))
        misplaced = sorted(k for k in other if given[k] is not None)
        if misplaced:
            raise InvalidInputError(
                f"option(s) {misplaced} do not apply to method={method!r}; it takes "
                f"{sorted(own)} (and X0, length_scale)"
            )
        options = {k: (own[k] if given[k] is None else given[k]) for k in own}
        positive = {k: v for k, v in options.items() if v is not None and k != "process_noise"}
        check_positive_options(**positive)
        if method == "kalman" and not (np.isfinite(options["process_noise"])
                                       and options["process_noise"] >= 0):
            raise InvalidInputError(
                f"process_noise must be a non-negative finite number; got {self.process_noise!r}")
        fixed_scale = self.length_scale
        if fixed_scale is not None:
            check_positive_options(length_scale=fixed_scale)
            fixed_scale = float(fixed_scale)
        self.options_ = options
        self._fixed_scale = fixed_scale
        self.X0_ = None if self.X0 is None else _motion_batch(self.X0, "X0")[0]
        self.n_updates_ = 0
        self.n_motions_ = 0
        self.n_iterations_ = 0
        self.gradient_norm_ = float("nan")
        self.kalman_filter_ = None
        self._moments = MotionMoments()
        self._scale = None                         # length scale of the current state
        self._X = None if self.X0_ is None else self.X0_.copy()   # gradient: input units
        self._step = options.get("step")

    def _started(self) -> bool:
        return hasattr(self, "options_")

    # Read-only aliases of the state without the trailing underscore.
    n_updates = property(lambda self: self.n_updates_ if self._started() else 0)
    n_motions = property(lambda self: self.n_motions_ if self._started() else 0)
    n_iterations = property(lambda self: self.n_iterations_ if self._started() else 0)
    gradient_norm = property(lambda self: self.gradient_norm_ if self._started() else float("nan"))
    kf = property(lambda self: self.kalman_filter_ if self._started() else None)
    options = property(lambda self: self.options_)

    # ------------------------------------------------------------------ public
    def update(self, A: ArrayLike, B: ArrayLike) -> "OnlineHandEye":
        """Add motions and refine X.

        Parameters
        ----------
        A, B : array_like, shape (4, 4) or (m, 4, 4)
            One motion pair or a batch with ``A_i X = X B_i`` (gripper and camera motions
            for eye-in-hand), in any length unit used consistently.

        Returns
        -------
        self

        Raises
        ------
        InvalidInputError
            For malformed motions (shape, NaN, not a rigid transform) or batches of
            different lengths; nothing is added then.
        """
        if not self._started():
            self._start()
        A = _motion_batch(A, "A")
        B = _motion_batch(B, "B")
        check_pose_count({"A": len(A), "B": len(B)}, minimum=1)
        batch = MotionMoments.from_motions(A, B)
        self._moments.merge(batch)
        self.n_updates_ += 1
        self.n_motions_ += len(A)
        scale = self._current_scale()
        if self.method == "gradient":
            self._update_gradient(scale)
        else:
            self._update_kalman(batch, scale)
        return self

    @property
    def X(self) -> np.ndarray:
        """The current estimate of X, (4, 4), in the input length unit.

        Raises
        ------
        DegenerateMotionError
            When no ``X0`` was given and the motions so far do not determine X: none yet,
            only (almost) pure translations, or rotation axes all parallel (one motion is
            never enough).  With ``X0``, the estimate is always defined (X0 itself before
            any data).
        """
        if not self._started():
            self._start()
        if self.X0_ is None:
            self._moments.require_informative("X")
        if self.method == "gradient":
            return self._X.copy()
        if self.kalman_filter_ is None:
            return self.X0_.copy()
        x = self.kalman_filter_.x[:, 0]
        R = geo.project_to_so3(unvec(x[:9]))
        return geo.make_transform(R, x[9:] * self._scale)

    @property
    def X_(self) -> np.ndarray:
        """:attr:`X`, under scikit-learn's name for fitted state."""
        return self.X

    # ------------------------------------------------------------------ internals
    def _current_scale(self) -> float:
        if self._fixed_scale is not None:
            return self._fixed_scale
        scale = self._moments.length_scale()
        if scale > 0 and np.isfinite(scale):
            return scale
        t0 = 0.0 if self.X0_ is None else float(np.linalg.norm(self.X0_[:3, 3]))
        return t0 if t0 > 0 else 1.0

    def _update_gradient(self, scale):
        opts = self.options_
        if self._X is None:
            try:
                self._moments.require_informative()
            except DegenerateMotionError:
                return  # nothing to descend from yet; X stays undefined
            starts = TETRAHEDRAL_STARTS
        else:
            starts = self._X.copy()
            starts[:3, 3] /= scale
        Q, q, c = self._moments.quadratic(scale, opts["translation_weight"])
        res = descend(Q, q, starts, c=c, max_iterations=int(opts["iterations"]),
                      tolerance=opts["tolerance"], step=self._step)
        if starts.ndim == 3:
            best = best_of(res)
            X, its = res.X[best], int(res.iterations[best])
            gnorm, step = float(res.gradient_norm[best]), float(res.step[best])
        else:
            X, its, gnorm, step = res.X, res.iterations, res.gradient_norm, res.step
        X = X.copy()
        X[:3, 3] *= scale
        self._X = X
        self.n_iterations_ += its
        self.gradient_norm_ = gnorm
        self._step = step

    def _update_kalman(self, batch: MotionMoments, scale):
        opts = self.options_
        if self.kalman_filter_ is None:
            # filterpy (the [kalman] extra) pulls in matplotlib: import it only when a
            # Kalman filter is made.
            require_extra("kalman", 'OnlineHandEye(method="kalman")')
            from filterpy.kalman import KalmanFilter

            kf = KalmanFilter(dim_x=12, dim_z=12)
            kf.F = np.eye(12)
            kf.P = opts["initial_covariance"] * np.eye(12)
            kf.x = np.zeros((12, 1))
            if self.X0_ is not None:
                kf.x[:9, 0] = vec(self.X0_[:3, :3])
                kf.x[9:, 0] = self.X0_[:3, 3] / scale
            self.kalman_filter_ = kf
        elif scale != self._scale:
            # t_X / L in the new unit: the translation rows and columns of the covariance too.
            r = self._scale / scale
            kf = self.kalman_filter_
            kf.x[9:] *= r
            kf.P[9:, :] *= r
            kf.P[:, 9:] *= r
        self._scale = scale
        sr = opts["rotation_noise"]
        st = sr if opts["translation_noise"] is None else opts["translation_noise"] / scale
        # sum H^T R^-1 H and sum H^T R^-1 z are the moments of the squared cost with the
        # translation rows weighted by (sr / st)^2, divided by sr^2.
        Qb, qb, _ = batch.quadratic(scale, (sr / st) ** 2)
        J = Qb * (batch.count / sr ** 2)
        h = qb * (batch.count / sr ** 2)
        lam, U = np.linalg.eigh(J)
        keep = lam > _INFORMATION_RANK_TOL * max(lam[-1], 0.0)
        root = np.sqrt(lam[keep])
        H_eq = root[:, None] * U[:, keep].T
        z_eq = (U[:, keep].T @ h) / root
        self.kalman_filter_.predict(Q=batch.count * opts["process_noise"] ** 2 * np.eye(12))
        self.kalman_filter_.update(z_eq[:, None], R=np.eye(int(keep.sum())), H=H_eq)
