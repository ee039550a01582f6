"""The cvxpy glue of the conic solvers (polynomial, convex): import on demand, solver choice.

cvxpy is an optional dependency (the ``[convex]`` extra) and slow to import, so it is imported
on first use; the conic solvers are tried in a fixed order of preference, each asked for the
same gap and feasibility tolerance.
"""
from __future__ import annotations

import warnings

from ..errors import DegenerateMotionError, InvalidInputError
from .._optional_dependencies import require_extra

__all__ = ["import_cvxpy", "solve_conic"]

# Conic solvers tried in this order when the caller does not name one: all three are
# interior-point or first-order codes that run locally without a licence.
_PREFERRED_SOLVERS = ("CLARABEL", "SCS", "ECOS")


def _solver_settings(name: str, tol: float) -> dict:
    """Keyword arguments asking solver `name` for gap and feasibility tolerance `tol`."""
    if name == "CLARABEL":
        return dict(tol_gap_abs=tol, tol_gap_rel=tol, tol_feas=tol, max_iter=400)
    if name == "SCS":
        return dict(eps_abs=tol, eps_rel=tol, max_iters=200_000)
    if name == "ECOS":
        return dict(abstol=tol, reltol=tol, feastol=tol, max_iters=400)
    return {}


def import_cvxpy():
    """cvxpy, imported on first use (importing it is slow, module notes)."""
    require_extra("convex", "the polynomial and convex hand-eye methods")
    import cvxpy

    return cvxpy


def solve_conic(problem, solver=None, *, what="the conic programme", tol=1e-9):
    """Solve a cvxpy problem with the first conic solver that works.

    Parameters
    ----------
    problem : cvxpy.Problem
    solver : str, optional
        A cvxpy solver name (``"CLARABEL"``, ``"SCS"``, ``"ECOS"``, ...); default: the first
        of Clarabel, SCS, ECOS that is installed, falling back to the next one when a
        solver errors out or stops without a solution.
    what : str
        How error messages name the problem.
    tol : float
        Gap and feasibility tolerance asked of the solver (the defaults are 1e-8 for
        Clarabel, 1e-4 for SCS).  A solver that stops short of it with a usable point
        reports ``"optimal_inaccurate"``, which is accepted and passed on.

    Returns
    -------
    name, status : str
        The solver that solved it and cvxpy's status (``"optimal"`` or
        ``"optimal_inaccurate"``).

    Raises
    ------
    InvalidInputError
        When `solver` is not installed.
    DegenerateMotionError
        When the problem is infeasible or unbounded, or no solver produced a solution.
    """
    cp = import_cvxpy()
    installed = cp.installed_solvers()
    if solver is not None:
        name = str(solver).upper()
        if name not in installed:
            raise InvalidInputError(
                f"solver={solver!r} is not an installed cvxpy solver; installed: {installed}")
        candidates = [name]
    else:
        candidates = [s for s in _PREFERRED_SOLVERS if s in installed]
        if not candidates:
            raise InvalidInputError(
                f"none of the conic solvers {_PREFERRED_SOLVERS} is installed (cvxpy has "
                f"{installed}); pip install clarabel")
    failures = []
    for name in candidates:
        try:
            with warnings.catch_warnings():
                # cvxpy warns on "optimal_inaccurate"; the status is returned instead.
                warnings.filterwarnings("ignore", message="Solution may be inaccurate",
                                        category=UserWarning)
                problem.solve(solver=name, **_solver_settings(name, tol))
        except cp.error.SolverError as exc:
            failures.append(f"{name}: {exc}")
            continue
        status = problem.status
        if status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE):
            return name, status
        if status in (cp.INFEASIBLE, cp.UNBOUNDED, cp.INFEASIBLE_INACCURATE,
                      cp.UNBOUNDED_INACCURATE):
            raise DegenerateMotionError(
                f"{what} is {status} according to {name}: the motions cannot determine X")
        failures.append(f"{name}: status {status}")
    raise DegenerateMotionError(f"no conic solver solved {what}: " + "; ".join(failures))
