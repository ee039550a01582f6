"""The 3x3 solve of the closed forms' last step agrees with LAPACK's."""
import numpy as np
import pytest

from axxb_cv.linalg3 import solve_spd3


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
