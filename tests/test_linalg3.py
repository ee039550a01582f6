"""The 3x3 algebra of the closed forms' last step agrees with LAPACK's.

The eigenvalue-ratio bounds must never exceed the ratios of LAPACK's eigenvalues (a rank test
that trusts them would otherwise pass a singular matrix), and the rank test built on them
must answer exactly as the LAPACK test does.
"""
import numpy as np
import pytest

from axxb_cv._linalg3 import eigenvalue_ratio_bounds, solve_spd3, solve_spd3_floats
from axxb_cv.solvers._common import rank_deficient, rank_deficient3


def _spd(rng, condition):
    Q = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    return Q @ np.diag([1.0, condition ** 0.5, condition]) @ Q.T


@pytest.mark.parametrize("condition", [1.0, 1e3, 1e8, 1e11])
def test_solve_spd3_matches_lapack_to_its_condition(condition):
    rng = np.random.default_rng(7)
    for _ in range(200):
        S, b = _spd(rng, condition) * 10.0 ** rng.uniform(-6, 6), rng.normal(size=3)
        x = solve_spd3(S, b)
        expected = np.linalg.solve(S, b)
        # both are backward stable: they differ by about condition * eps relatively
        assert np.linalg.norm(x - expected) <= 50 * condition * 2.2e-16 * np.linalg.norm(expected)


def test_solve_spd3_takes_nested_lists_and_returns_an_array():
    x = solve_spd3([[4.0, 1.0, 0.0], [1.0, 3.0, 0.0], [0.0, 0.0, 2.0]], [1.0, 2.0, 4.0])
    assert isinstance(x, np.ndarray) and x.shape == (3,)
    np.testing.assert_allclose(x, [1 / 11, 7 / 11, 2.0], rtol=1e-15)


def test_solve_spd3_falls_back_to_lapack_for_an_indefinite_matrix():
    S = np.array([[1.0, 2.0, 0.0], [2.0, 1.0, 0.0], [0.0, 0.0, -3.0]])
    b = np.array([1.0, -1.0, 2.0])
    np.testing.assert_allclose(solve_spd3(S, b), np.linalg.solve(S, b), rtol=1e-14)


@pytest.mark.parametrize("S", [np.array([[4.0, 1.0, 0.0], [1.0, 3.0, 0.0], [0.0, 0.0, 2.0]]),
                               np.array([[1.0, 2.0, 0.0], [2.0, 1.0, 0.0], [0.0, 0.0, -3.0]])],
                         ids=["cholesky", "indefinite fallback"])
def test_solve_spd3_floats_gives_the_same_solve_as_python_floats(S):
    b = [1.0, -1.0, 2.0]
    x = solve_spd3_floats(S, b)
    assert isinstance(x, tuple) and len(x) == 3 and all(type(v) is float for v in x)
    np.testing.assert_array_equal(x, solve_spd3(S, b))
    np.testing.assert_allclose(x, np.linalg.solve(S, b), rtol=1e-14)


def _symmetric(rng, count):
    """Symmetric 3x3 matrices with eigenvalues spread over 17 decades, some nearly double
    (l1 ~ l2 or l2 ~ l3: where closed-form eigenvalues lose digits), some slightly
    indefinite (rounded scatter matrices), at sizes from 1e-5 to 1e5."""
    for _ in range(count):
        Q = np.linalg.qr(rng.normal(size=(3, 3)))[0]
        lam = np.sort(10.0 ** rng.uniform(-17, 0, 3))[::-1] * 10.0 ** rng.uniform(-5, 5)
        case = rng.integers(4)
        if case == 1:
            lam[2] = -lam[2] * rng.uniform(0, 1e-3)
        elif case == 2:
            lam[1] = lam[0] * (1.0 - rng.uniform(0, 1e-9))
        elif case == 3:
            lam[2] = lam[1] * (1.0 - rng.uniform(0, 1e-9))
        S = (Q * lam) @ Q.T
        yield 0.5 * (S + S.T)


@pytest.mark.slow
def test_eigenvalue_ratio_bounds_never_exceed_lapacks_ratios():
    rng = np.random.default_rng(11)
    for S in _symmetric(rng, 20000):
        lam = np.linalg.eigvalsh(S)[::-1]
        mid, low = eigenvalue_ratio_bounds(S)
        # LAPACK's eigenvalues are exact to about eps * l1: the bounds may not exceed its
        # ratios by more than that
        assert mid <= max(lam[1], 0.0) / lam[0] * (1 + 1e-9) + 4e-16
        assert low <= max(lam[2], 0.0) / lam[0] * (1 + 1e-9) + 4e-16


@pytest.mark.parametrize("lam, mid_at_least, low_at_least", [
    ((1.0, 1.0, 1.0), 0.3, 0.19),            # isotropic: within a factor of 6 of the ratios
    ((1.0, 1e-2, 1e-4), 3e-3, 9e-5),
    ((5.0, 2.0, 1e-9), 0.1, 0.5e-10),
])
def test_eigenvalue_ratio_bounds_are_within_a_small_factor_of_the_ratios(lam, mid_at_least,
                                                                         low_at_least):
    Q = np.linalg.qr(np.random.default_rng(3).normal(size=(3, 3)))[0]
    mid, low = eigenvalue_ratio_bounds((Q * np.array(lam)) @ Q.T)
    assert mid >= mid_at_least and low >= low_at_least


@pytest.mark.parametrize("S", [
    np.zeros((3, 3)),
    np.diag([1.0, 0.0, 0.0]),                 # rank one
    np.diag([1.0, 1.0, 0.0]),                 # rank two
    np.diag([1.0, -1.0, -1.0]),               # positive determinant, not definite
    np.diag([np.nan, 1.0, 1.0]),
    np.diag([np.inf, 1.0, 1.0]),
], ids=["zero", "rank-1", "rank-2", "indefinite", "nan", "inf"])
def test_eigenvalue_ratio_bounds_certify_nothing_where_a_ratio_is_zero(S):
    mid, low = eigenvalue_ratio_bounds(S)
    assert low == 0.0
    if not np.isfinite(S).all() or np.linalg.eigvalsh(S)[1] <= 0:
        assert mid == 0.0


def test_rank_deficient3_answers_as_the_lapack_test():
    rng = np.random.default_rng(12)
    for S in _symmetric(rng, 5000):
        expected = rank_deficient(np.linalg.eigvalsh(S))
        assert rank_deficient3(S) == expected
        assert rank_deficient3(S.tolist()) == expected
