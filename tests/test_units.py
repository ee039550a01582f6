"""Every length a method returns is in the input's unit: in X, in ``extras`` and in diagnostics.

The same noisy scene is calibrated in metres and in millimetres (every translation times
1000).  Lengths must come back 1000 times larger, squared lengths 1e6 times, and every other
number unchanged.  Each extra is classified below; an extra that is not in the table fails the
test, so a new one has to be classified (and converted) before it ships.
"""
from __future__ import annotations

import numpy as np
import pytest

import axxb_cv
from axxb_cv.synthetic import random_scene

MM = 1000.0
# Iterative methods stop at a relative tolerance; closed forms agree to rounding.
RTOL = 1e-6


def _kron_x(v):        # [vec(R) (9, dimensionless), t (3, length)]
    return np.r_[np.ones(9), np.full(3, MM)]


def _dual_quaternion_x(v):    # [q (4, dimensionless), q' (4, length)]
    return np.r_[np.ones(4), np.full(4, MM)]


def _transform(v):     # (4, 4): rotation and bottom row unchanged, translation a length
    f = np.ones((4, 4))
    f[:3, 3] = MM
    return f


def _covariance(v):    # (6, 6) over [omega, v]
    f = np.ones((6, 6))
    f[3:, :] *= MM
    f[:, 3:] *= MM
    return f


#: extra key -> factor (a number, or a function of the value giving elementwise factors).
LENGTH_FACTORS = {
    "Y": _transform,
    "initial": _transform,
    "covariance": _covariance,
    "camera_covariance": _covariance,
    "covariance_XY": lambda v: np.kron(np.ones((2, 2)), _covariance(None)),
    "noise": lambda v: np.array([1.0, MM]),          # (rotation sigma, translation sigma)
    "length_scale": MM,
    "translation_max_residual": MM,
}
#: keys whose value depends on the method (x of the two convex solvers).
PER_METHOD = {("convex_kronecker", "x"): _kron_x, ("convex_dual_quaternion", "x"): _dual_quaternion_x}
#: counts of an iterative solver's steps: unit-free, but rounding may change them by a few.
COUNTS = {"nfev", "iterations", "n_fits"}
#: the SDP's by-products at the level of its tolerance (about 1e-7 of the unit-size cost).
SOLVER_NOISE = {"artefact_weight", "gap", "relative_gap", "sdp_dual_slack_min_eigenvalue",
                "dual_min_eigenvalue"}
#: dimensionless extras: flags, names, and quantities of the normalised problem.
DIMENSIONLESS = COUNTS | {
    "n_motions_used", "cost", "status", "solver", "max_residual", "max_residual_final",
    "reference_quaternion", "converged", "eigenvalues_A", "eigenvalues_B",
    "candidates", "candidate", "notes", "lambda1", "lambda2",
    # the polynomial method's certificate: eigenvalues and costs of the normalised problem
    "rank", "raw_rank", "eigenvalues", "purified_eigenvalues", "artefact_weight", "lower_bound",
    "upper_bound", "gap", "relative_gap", "sdp_primal_value", "sdp_dual_slack_min_eigenvalue",
    "dual_min_eigenvalue", "order", "tight",
}


def _scenes():
    m = random_scene(10, rotation_noise=2e-3, translation_noise=2e-3, max_angle_deg=40,
                     random_state=21)
    Gmm, Cmm = m.T_gripper2base.copy(), m.T_target2cam.copy()
    Gmm[:, :3, 3] *= MM
    Cmm[:, :3, 3] *= MM
    return (m.T_gripper2base, m.T_target2cam), (Gmm, Cmm)


def _compare(method, key, a, b, path):
    if isinstance(a, dict):
        assert isinstance(b, dict) and a.keys() == b.keys(), path
        for k in a:
            _compare(method, k, a[k], b[k], f"{path}.{k}")
        return
    if isinstance(a, (str, bool, type(None))) or isinstance(a, (np.bool_,)):
        assert a == b, path
        return
    if (method, key) in PER_METHOD:
        factor = PER_METHOD[(method, key)]
    elif key in LENGTH_FACTORS:
        factor = LENGTH_FACTORS[key]
    else:
        assert key in DIMENSIONLESS, (
            f"extras[{path!r}] of {method!r} is not classified: add it to LENGTH_FACTORS (and "
            "return it in the input's unit) or to DIMENSIONLESS")
        factor = 1.0
        if key in COUNTS:
            return
    va = np.asarray(a, dtype=float)
    vb = np.asarray(b, dtype=float)
    f = factor(va) if callable(factor) else factor
    # Entries at the level of a solver's tolerance (a zero translation of a start, the
    # vanishing eigenvalues of a rank-one SDP solution at ~1e-6 of the largest) compare
    # absolutely.
    atol = 1e-5 * float(np.max(np.abs(vb), initial=0.0)) + (1e-6 if key in SOLVER_NOISE else 1e-12)
    np.testing.assert_allclose(vb, f * va, rtol=RTOL, atol=atol, err_msg=f"extras[{path!r}] of {method}")


@pytest.mark.parametrize("method", axxb_cv.available_methods())
def test_every_length_is_in_the_input_unit(method):
    (G, C), (Gmm, Cmm) = _scenes()
    pairs = "consecutive" if method == "batch" else "all"   # the batch method's own form
    a = axxb_cv.calibrate_hand_eye(G, C, method=method, pairs=pairs)
    b = axxb_cv.calibrate_hand_eye(Gmm, Cmm, method=method, pairs=pairs)
    np.testing.assert_allclose(b.R, a.R, atol=1e-7)
    np.testing.assert_allclose(b.t, MM * a.t, rtol=RTOL, atol=1e-9)
    np.testing.assert_allclose(b.translation_residuals, MM * a.translation_residuals,
                               rtol=1e-5, atol=1e-9)
    np.testing.assert_allclose(b.covariance, _covariance(None) * a.covariance, rtol=1e-5,
                               atol=1e-12 * np.abs(b.covariance).max())
    assert b.diagnostics == a.diagnostics
    _compare(method, "", a.extras, b.extras, "")
