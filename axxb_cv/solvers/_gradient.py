"""Ackerman et al. (2014): gradient descent on the Euclidean group SE(3).

M. K. Ackerman, A. Cheng, E. Boctor and G. Chirikjian, "Online ultrasound sensor
calibration using gradient descent on the Euclidean group", ICRA 2014.  The review,
section 3.7, eqs. 42-46.

The cost (the review's eq. 46) is taken with the *squared* Frobenius norm of the 4x4 difference,
``C(X) = sum_i ||A_i X - X B_i||_F^2`` (with an optional weight on the translation rows).  The
review writes the norm without the square; squaring keeps the cost smooth at a zero residual
(the plain norm has a kink there, so plain gradient descent would oscillate around the
noise-free answer instead of converging to it) and, above all, makes the cost a *quadratic*
in the twelve entries ``x = [vec(R_X); t_X]`` whose sums over the motions are sufficient
statistics.  That quadratic, the descent and its starts are in :mod:`axxb_cv.solvers._descent`,
shared with the online form (:class:`axxb_cv.OnlineHandEye`); this module is the batch solver.
"""
from __future__ import annotations

import numpy as np

from .._validation import as_transform_batch
from ..errors import DegenerateMotionError
from ._descent import (TETRAHEDRAL_STARTS, MotionMoments, best_of, check_positive_options,
                      descend, tangent_hessian)

__all__ = ["solve_gradient"]

# Relative eigenvalue of the tangent Hessian below which a direction counts as undetermined.
_HESSIAN_RANK_TOL = 1e-12


def solve_gradient(A, B, *, X0=None, max_iterations=20_000, tolerance=1e-10, step=1.0,
                   translation_weight=1.0, length_scale=1.0):
    """Gradient descent on SE(3) for ``sum ||A_i X - X B_i||_F^2`` (the review, section 3.7).

    Runs :func:`~axxb_cv.solvers._descent.descend` (the review's eqs. 42-45 with the squared
    cost of eq. 46) on all motions to convergence, by default from twelve starts (see Notes).

    Parameters
    ----------
    A, B : ndarray, shape (m, 4, 4)
        Motions with ``A_i X = X B_i``, validated, in normalised length units.
    X0 : array_like, shape (4, 4), optional
        A single start instead of the twelve, in the *input* length unit (its translation
        is divided by ``length_scale``).
    max_iterations : int, default 20000
    tolerance : float, default 1e-10
        On the norm of the gradient of the mean cost (normalised units); the rotation error
        it leaves is about ``tolerance / lambda_min`` radians, ``lambda_min`` the smallest
        Hessian eigenvalue (small when the motions rotate little or about nearly parallel
        axes).
    step : float, default 1.0
        First trial step of the line search.
    translation_weight : float, default 1.0
        Weight of the translation residuals (normalised units) against the rotation
        residuals; 1 is the Frobenius norm of the 4x4 difference.  On noisy data the best
        weight is about ``(rotation residual / translation residual)^2`` (the rows weighted
        by their inverse noise variances): when the translation rows are the noisier ones in
        normalised units, 1 weighs them too much and a smaller weight gives a more accurate
        rotation.
    length_scale : float
        Supplied by the registry: the unit of the normalised lengths (for ``X0``).

    Returns
    -------
    R : ndarray (3, 3)
    t : ndarray (3,)
        Normalised length unit.
    extras : dict
        ``iterations`` (int, of the retained start), ``cost`` (the final
        ``sum ||A_i X - X B_i||_F^2`` with the translation weight, normalised units) and
        ``converged`` (always True: otherwise the solver raises).

    Raises
    ------
    DegenerateMotionError
        When no start converges within ``max_iterations`` or the Hessian at the result is
        singular (the motions leave a direction of X free).
    InvalidInputError
        For a malformed ``X0`` or out-of-range numeric options.

    Notes
    -----
    No closed-form estimate is used, so the result shows the descent converging on its
    own.  The cost has local minima on SO(3), about half a turn away from the global one, so
    one start is not enough without a guess.  By default the descent therefore starts,
    vectorised, from the twelve rotations of the tetrahedral group (with zero translation;
    :data:`~axxb_cv.solvers._descent.TETRAHEDRAL_STARTS`), one of which is within 90 degrees
    of any X, so nearer the global minimum than the local ones, and keeps the converged
    result of lowest cost.
    """
    check_positive_options(max_iterations=max_iterations, tolerance=tolerance, step=step,
                           translation_weight=translation_weight)
    if X0 is None:
        starts = TETRAHEDRAL_STARTS
    else:
        starts = as_transform_batch(np.asarray(X0, dtype=float)[None], "X0")
        starts[:, :3, 3] /= length_scale
    moments = MotionMoments.from_motions(A, B)
    Q, q, c = moments.quadratic(1.0, translation_weight)
    res = descend(Q, q, starts, c=c, max_iterations=int(max_iterations),
                  tolerance=float(tolerance), step=float(step))
    best = best_of(res)
    if not res.converged[best]:
        raise DegenerateMotionError(
            f"gradient descent did not converge: after {res.iterations[best]} iterations the "
            f"gradient norm is {res.gradient_norm[best]:.3g} (tolerance {tolerance:g}); the "
            "motions may nearly fail to determine X (near-parallel rotation axes, tiny "
            "rotations); raise max_iterations or tolerance, or use a closed-form method"
        )
    X = res.X[best]
    lam = np.linalg.eigvalsh(tangent_hessian(Q, X))
    if not lam[0] > _HESSIAN_RANK_TOL * max(lam[-1], 1e-300):
        raise DegenerateMotionError(
            "the motions leave a direction of X undetermined (singular Hessian of the cost at "
            f"the result: eigenvalues {lam[0]:.3g} .. {lam[-1]:.3g})"
        )
    return X[:3, :3], X[:3, 3], {"iterations": int(res.iterations[best]),
                                 "cost": moments.count * float(res.cost[best]),
                                 "converged": True}
