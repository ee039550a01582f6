"""Unit and property tests of axxb_cv.geometry.

Tolerances are stated with their reason.  The recurring ones:

- ``EXACT`` (1e-14): a computation of O(1) quantities with a few dozen flops, so a
  handful of ulps (eps = 2.2e-16) of rounding, with a margin of about 50.
- ``LOOSE`` (1e-12): chains of several maps (exp then log then exp, SVD, expm from
  scipy) whose rounding adds up, or comparisons with an independent implementation.
"""
from __future__ import annotations

import warnings

import numpy as np
import pytest
from scipy.linalg import expm
from scipy.spatial.transform import Rotation

from axxb_cv import geometry as g
from axxb_cv.errors import InvalidInputError

EXACT = 1e-14
LOOSE = 1e-12


# ----------------------------------------------------------------------------------
# helpers
# ----------------------------------------------------------------------------------
def random_axes(rng, n):
    v = rng.normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def random_rotvecs(rng, n, low=0.0, high=np.pi):
    """Rotation vectors with uniform axes and angles uniform in [low, high)."""
    return random_axes(rng, n) * rng.uniform(low, high, size=(n, 1))


def random_rotations(rng, n):
    return Rotation.random(n, random_state=rng).as_matrix()


def random_transforms(rng, n, scale=1.0):
    return g.make_transform(random_rotations(rng, n), scale * rng.normal(size=(n, 3)))


def se3_hat(xi):
    """4x4 matrix form [[hat(omega), v], [0, 0]] of se(3) vectors [omega, v]."""
    xi = np.asarray(xi, dtype=float)
    M = np.zeros(xi.shape[:-1] + (4, 4))
    M[..., :3, :3] = g.hat(xi[..., :3])
    M[..., :3, 3] = xi[..., 3:]
    return M


def se3_vee(M):
    return np.concatenate([g.vee(M[..., :3, :3]), M[..., :3, 3]], axis=-1)


def to_scalar_first(q_xyzw):
    return np.roll(q_xyzw, 1, axis=-1)


def to_scalar_last(q_wxyz):
    return np.roll(q_wxyz, -1, axis=-1)


def assert_same_rotation_quat(q1, q2, atol):
    """q and -q are the same rotation: compare up to the sign, element by element."""
    d = np.minimum(np.linalg.norm(q1 - q2, axis=-1), np.linalg.norm(q1 + q2, axis=-1))
    assert np.max(d) <= atol


@pytest.fixture
def rng(request):
    # A distinct, fixed seed per test so that tests do not share random streams.
    seed = sum(map(ord, request.node.name))
    return np.random.default_rng(seed)


# Angle regimes for the exp/log round trips: (low, high) of the angle in radians.
REGIMES = {
    "generic": (1e-2, np.pi - 1e-2),
    "tiny": (1e-12, 1e-6),
    "small_series_boundary": (0.5e-2, 2e-2),
    "near_pi": (np.pi - 1e-3, np.pi - 1e-9),
}


def regime_rotvecs(rng, regime, n=200):
    low, high = REGIMES[regime]
    if regime in ("tiny", "near_pi"):
        # Spread over the orders of magnitude, not just the top decade.
        if regime == "tiny":
            angles = 10.0 ** rng.uniform(np.log10(low), np.log10(high), size=(n, 1))
        else:
            gaps = 10.0 ** rng.uniform(-9, -3, size=(n, 1))
            angles = np.pi - gaps
    else:
        angles = rng.uniform(low, high, size=(n, 1))
    return random_axes(rng, n) * angles


# ----------------------------------------------------------------------------------
# hat / vee
# ----------------------------------------------------------------------------------
def test_hat_is_cross_product_and_vee_inverts_it(rng):
    v = rng.normal(size=(50, 3))
    u = rng.normal(size=(50, 3))
    S = g.hat(v)
    assert S.shape == (50, 3, 3)
    np.testing.assert_allclose(np.einsum("nij,nj->ni", S, u), np.cross(v, u), atol=EXACT)
    np.testing.assert_array_equal(S, -np.swapaxes(S, -1, -2))
    np.testing.assert_array_equal(g.vee(S), v)


def test_vee_reads_lower_skew_entries():
    S = np.arange(9.0).reshape(3, 3)
    np.testing.assert_array_equal(g.vee(S), [S[2, 1], S[0, 2], S[1, 0]])


# ----------------------------------------------------------------------------------
# SO(3) exp / log
# ----------------------------------------------------------------------------------
def test_so3_exp_matches_scipy(rng):
    # Angles up to 2 pi: the exponential is defined for every rotation vector.
    w = random_rotvecs(rng, 300, 0.0, 2 * np.pi)
    np.testing.assert_allclose(g.so3_exp(w), Rotation.from_rotvec(w).as_matrix(), atol=EXACT)


def test_so3_exp_is_a_rotation(rng):
    R = g.so3_exp(random_rotvecs(rng, 300, 0.0, 10.0))
    assert np.max(g.orthonormality_error(R)) <= EXACT
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=EXACT)


def test_so3_log_matches_scipy(rng):
    # Away from pi, where the rotation vector is unique.
    R = g.so3_exp(random_rotvecs(rng, 300, 0.0, np.pi - 1e-3))
    np.testing.assert_allclose(g.so3_log(R), Rotation.from_matrix(R).as_rotvec(), atol=LOOSE)


@pytest.mark.parametrize("regime", list(REGIMES))
def test_so3_log_exp_round_trip(rng, regime):
    w = regime_rotvecs(rng, regime)
    back = g.so3_log(g.so3_exp(w))
    err = np.linalg.norm(back - w, axis=-1)
    if regime == "tiny":
        # Relative accuracy must survive: R - I carries the whole signal, and both the
        # series in exp and atan2 + series in log are exact to a few ulps of |w|.
        assert np.max(err / np.linalg.norm(w, axis=-1)) <= 1e-13
    else:
        # Absolute accuracy of a few ulps of pi, also within 1e-9 of pi, where an
        # arccos angle or a skew-part axis would lose up to half of the digits.
        assert np.max(err) <= 1e-13


@pytest.mark.parametrize("regime", list(REGIMES))
def test_so3_exp_log_round_trip(rng, regime):
    R = g.so3_exp(regime_rotvecs(rng, regime))
    np.testing.assert_allclose(g.so3_exp(g.so3_log(R)), R, atol=EXACT)


def test_so3_log_of_random_rotations_round_trips(rng):
    R = random_rotations(rng, 500)
    w = g.so3_log(R)
    assert np.all(np.linalg.norm(w, axis=-1) <= np.pi + EXACT)
    np.testing.assert_allclose(g.so3_exp(w), R, atol=EXACT)


def test_exactly_zero():
    # Exact, not approximate: the identity must not pick up rounding noise.
    np.testing.assert_array_equal(g.so3_exp(np.zeros(3)), np.eye(3))
    np.testing.assert_array_equal(g.so3_log(np.eye(3)), np.zeros(3))
    np.testing.assert_array_equal(g.se3_exp(np.zeros(6)), np.eye(4))
    np.testing.assert_array_equal(g.se3_log(np.eye(4)), np.zeros(6))
    np.testing.assert_array_equal(g.rotation_angle(np.eye(3)), 0.0)
    np.testing.assert_array_equal(g.quat_from_matrix(np.eye(3)), [1.0, 0.0, 0.0, 0.0])
    np.testing.assert_array_equal(g.quat_to_rotvec([1.0, 0.0, 0.0, 0.0]), np.zeros(3))


@pytest.mark.parametrize(
    "axis",
    [[1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 0], [1, -1, 1], [0.3, -0.2, 0.9]],
)
def test_exactly_pi(axis):
    n = np.asarray(axis, dtype=float)
    n /= np.linalg.norm(n)
    # The exact matrix: 2 n n^T - I, symmetric, zero skew part.
    R_exact = 2.0 * np.outer(n, n) - np.eye(3)
    for R in (R_exact, g.so3_exp(np.pi * n)):
        w = g.so3_log(R)
        # +n and -n are both right at pi; neither may be anything else.
        d = min(np.linalg.norm(w - np.pi * n), np.linalg.norm(w + np.pi * n))
        assert d <= EXACT
        np.testing.assert_allclose(g.so3_exp(w), R, atol=EXACT)
        np.testing.assert_allclose(g.rotation_angle(R), np.pi, atol=EXACT)


def test_rotation_angle(rng):
    w = random_rotvecs(rng, 300, 0.0, np.pi)
    R = g.so3_exp(w)
    np.testing.assert_allclose(g.rotation_angle(R), np.linalg.norm(w, axis=-1), atol=EXACT)
    np.testing.assert_allclose(
        g.rotation_angle(R), Rotation.from_matrix(R).magnitude(), atol=LOOSE
    )


@pytest.mark.parametrize("angle", [1e-10, 1e-8, 1e-6])
def test_rotation_angle_tiny_is_relative_accurate(angle):
    # arccos((trace - 1) / 2) returns 0 or ~1.5e-8 here; atan2 keeps the digits.
    R = g.so3_exp([angle, 0.0, 0.0])
    np.testing.assert_allclose(g.rotation_angle(R), angle, rtol=1e-12)


def test_rotation_distance_deg(rng):
    n = random_axes(rng, 40)
    a = rng.uniform(0.0, np.pi / 2, size=(40, 1))
    b = rng.uniform(0.0, np.pi / 2, size=(40, 1))
    R1, R2 = g.so3_exp(a * n), g.so3_exp(b * n)
    expected = np.degrees(np.abs(a - b))[:, 0]
    np.testing.assert_allclose(g.rotation_distance_deg(R1, R2), expected, atol=1e-11)
    np.testing.assert_allclose(g.rotation_distance_deg(R2, R1), expected, atol=1e-11)
    # Broadcasting: one rotation against a batch.
    d = g.rotation_distance_deg(np.eye(3), R1)
    np.testing.assert_allclose(d, np.degrees(a[:, 0]), atol=1e-11)
    # Bi-invariance: Q R1 P vs Q R2 P keeps the distance.
    Q, P = random_rotations(rng, 2)
    np.testing.assert_allclose(
        g.rotation_distance_deg(Q @ R1 @ P, Q @ R2 @ P), expected, atol=1e-10
    )


def test_series_coefficients_match_high_precision():
    # The Taylor branches below 1e-2 rad and the closed forms above must agree with
    # the true functions; mpmath evaluates them with 50 digits on both sides of the
    # switch and at angles where cancellation would ruin a float64 closed form.
    import mpmath   # a test dependency ([test] extra)
    mpmath.mp.dps = 50
    ts = [1e-9, 1e-5, 3e-3, 0.999e-2, 1.001e-2, 0.3, 2.0, np.pi]
    funcs = {
        g._sinc: lambda t: mpmath.sin(t) / t,
        g._one_minus_cos_over_t2: lambda t: (1 - mpmath.cos(t)) / t**2,
        g._t_minus_sin_over_t3: lambda t: (t - mpmath.sin(t)) / t**3,
        g._inverse_jacobian_coefficient: lambda t: (1 - (t / 2) * mpmath.cot(t / 2)) / t**2,
    }
    for f, exact in funcs.items():
        got = f(np.array(ts))
        want = np.array([float(exact(mpmath.mpf(t))) for t in ts])
        # Closed forms with cancellation ((t - sin t) / t^3 just above 1e-2) keep
        # about 11 digits; the series are exact to rounding.
        np.testing.assert_allclose(got, want, rtol=1e-10, err_msg=f.__name__)


# ----------------------------------------------------------------------------------
# SO(3) right Jacobian and its inverse
# ----------------------------------------------------------------------------------
JACOBIAN_REGIMES = list(REGIMES) + ["generic_beyond_pi"]


def jacobian_rotvecs(rng, regime, n=50):
    if regime == "generic_beyond_pi":
        # J_r is defined for any angle (singular only at 2 pi k); the forward map is tested
        # there too.
        return random_axes(rng, n) * rng.uniform(np.pi, 2 * np.pi - 0.5, size=(n, 1))
    return regime_rotvecs(rng, regime, n)


@pytest.mark.parametrize("regime", JACOBIAN_REGIMES)
def test_so3_right_jacobian_is_the_first_order_change_of_exp(rng, regime):
    w = jacobian_rotvecs(rng, regime)
    d = 1e-7 * rng.normal(size=w.shape)
    J = g.so3_right_jacobian(w)
    lhs = g.so3_exp(w + d)
    rhs = g.so3_exp(w) @ g.so3_exp(np.einsum("nij,nj->ni", J, d))
    # exp(w + d) = exp(w) exp(J_r d) + O(|d|^2), |d|^2 ~ 3e-14 (with an O(1) constant).
    np.testing.assert_allclose(lhs, rhs, atol=2e-13)


@pytest.mark.parametrize("regime", JACOBIAN_REGIMES)
def test_so3_right_jacobian_matches_central_differences(rng, regime):
    # Column k of J_r is d/dh log(exp(w)^T exp(w + h e_k)) at h = 0.  Central differences
    # with h = 1e-6: truncation O(h^2) ~ 1e-12, rounding ~ eps / h ~ 1e-10.  The right and
    # left Jacobians differ by hat(w) to first order, O(1) in the generic regimes.
    h = 1e-6
    w = jacobian_rotvecs(rng, regime, n=20)
    Rt = np.swapaxes(g.so3_exp(w), -1, -2)
    cols = []
    for e in np.eye(3):
        plus = g.so3_log(Rt @ g.so3_exp(w + h * e))
        minus = g.so3_log(Rt @ g.so3_exp(w - h * e))
        cols.append((plus - minus) / (2 * h))
    numeric = np.stack(cols, axis=-1)
    np.testing.assert_allclose(g.so3_right_jacobian(w), numeric, atol=1e-9)


def test_so3_right_jacobian_left_form_is_the_V_of_se3_exp(rng):
    # J_l(w) = J_r(-w) is the V with t = V v of se3_exp.
    w = np.concatenate([regime_rotvecs(rng, r, 20) for r in REGIMES])
    v = rng.normal(size=w.shape)
    t = g.se3_exp(np.concatenate([w, v], axis=-1))[..., :3, 3]
    np.testing.assert_allclose(np.einsum("nij,nj->ni", g.so3_right_jacobian(-w), v), t,
                               atol=EXACT)


@pytest.mark.parametrize("regime", list(REGIMES))
def test_so3_right_jacobian_inverse_inverts_it(rng, regime):
    w = regime_rotvecs(rng, regime, n=100)
    J = g.so3_right_jacobian(w)
    Jinv = g.so3_right_jacobian_inverse(w)
    # Entries are O(1) (O(pi^2) for hat(w)^2 near pi), a few dozen flops each.
    np.testing.assert_allclose(J @ Jinv, np.broadcast_to(np.eye(3), J.shape), atol=LOOSE)
    np.testing.assert_allclose(Jinv @ J, np.broadcast_to(np.eye(3), J.shape), atol=LOOSE)


@pytest.mark.parametrize("angle", [1e-6, 0.3, 2.0, np.pi - 1e-3])
def test_so3_right_jacobian_inverse_is_the_first_order_change_of_log(rng, angle):
    # log(exp(w) exp(d)) = w + J_r^-1 d + O(|d|^2) while the angle stays below pi.
    w = random_axes(rng, 20) * angle
    d = 1e-7 * rng.normal(size=w.shape)
    got = g.so3_log(g.so3_exp(w) @ g.so3_exp(d))
    want = w + np.einsum("nij,nj->ni", g.so3_right_jacobian_inverse(w), d)
    np.testing.assert_allclose(got, want, atol=1e-12)


def test_so3_right_jacobians_at_zero_and_pi():
    np.testing.assert_array_equal(g.so3_right_jacobian(np.zeros(3)), np.eye(3))
    np.testing.assert_array_equal(g.so3_right_jacobian_inverse(np.zeros(3)), np.eye(3))
    # At exactly pi the closed forms stay finite (cot(pi/2) = 0: D = 1 / pi^2) and inverse.
    w = np.array([0.0, 0.0, np.pi])
    J = g.so3_right_jacobian(w)
    Jinv = g.so3_right_jacobian_inverse(w)
    assert np.all(np.isfinite(Jinv))
    np.testing.assert_allclose(Jinv, np.linalg.inv(J), atol=LOOSE)
    # About the axis, J_r is 1 (a rotation about omega commutes with exp(omega)).
    np.testing.assert_allclose(J @ w, w, atol=EXACT)


def test_so3_right_jacobians_are_continuous_at_the_series_switch(rng):
    # Just below and above the 1e-2 rad cut-off: the series and the closed form agree.
    axis = random_axes(rng, 1)[0]
    for f in (g.so3_right_jacobian, g.so3_right_jacobian_inverse):
        below = f(axis * g._SERIES_ANGLE * (1 - 1e-12))
        above = f(axis * g._SERIES_ANGLE * (1 + 1e-12))
        np.testing.assert_allclose(below, above, atol=EXACT, err_msg=f.__name__)


# ----------------------------------------------------------------------------------
# vec / unvec
# ----------------------------------------------------------------------------------
def test_vec_stacks_columns_and_unvec_inverts_it(rng):
    M = rng.normal(size=(4, 5, 3, 3))
    v = g.vec(M)
    assert v.shape == (4, 5, 9)
    for i in range(3):
        for j in range(3):
            np.testing.assert_array_equal(v[..., 3 * j + i], M[..., i, j])
    np.testing.assert_array_equal(g.unvec(v), M)


def test_vec_kronecker_identity(rng):
    # vec(P M Q) = (Q^T (x) P) vec(M): the convention of review eq. 29.
    P, M, Q = rng.normal(size=(3, 3, 3))
    np.testing.assert_allclose(g.vec(P @ M @ Q), np.kron(Q.T, P) @ g.vec(M), atol=EXACT * 10)


# ----------------------------------------------------------------------------------
# quaternions
# ----------------------------------------------------------------------------------
def test_quat_from_matrix_matches_scipy(rng):
    R = random_rotations(rng, 300)
    q = g.quat_from_matrix(R)
    q_scipy = to_scalar_first(Rotation.from_matrix(R).as_quat())
    assert_same_rotation_quat(q, q_scipy, atol=EXACT)
    np.testing.assert_allclose(np.linalg.norm(q, axis=-1), 1.0, atol=EXACT)
    assert np.all(q[:, 0] >= 0.0)


@pytest.mark.parametrize("regime", list(REGIMES))
def test_quat_from_matrix_round_trip_all_regimes(rng, regime):
    # Near pi, 1 + trace -> 0; Shepperd's choice of the largest component keeps the
    # quaternion accurate to rounding there as well.
    R = g.so3_exp(regime_rotvecs(rng, regime))
    q = g.quat_from_matrix(R)
    np.testing.assert_allclose(g.matrix_from_quat(q), R, atol=EXACT)
    # Angles below pi give quat_from_rotvec a positive w, the canonical sign.
    np.testing.assert_allclose(q, g.quat_from_rotvec(g.so3_log(R)), atol=1e-13)
    assert np.all(q[:, 0] >= 0.0)


def test_matrix_from_quat_matches_scipy_and_normalises(rng):
    q = rng.normal(size=(300, 4)) * rng.uniform(0.1, 10.0, size=(300, 1))
    R = g.matrix_from_quat(q)
    np.testing.assert_allclose(
        R, Rotation.from_quat(to_scalar_last(q)).as_matrix(), atol=EXACT
    )
    np.testing.assert_allclose(g.matrix_from_quat(3.7 * q), R, atol=EXACT)


def test_one_quaternion_in_floats_is_the_batch_arithmetic(rng):
    # One quaternion (a list of floats or a float64 (4,) array) is computed in Python floats
    # with the batch's arithmetic: the same matrix to the last bit.
    q = rng.normal(size=(20, 4)) * rng.uniform(0.1, 10.0, size=(20, 1))
    batch = g.matrix_from_quat(q)
    for qi, Ri in zip(q, batch):
        np.testing.assert_array_equal(g.matrix_from_quat(qi), Ri)
        np.testing.assert_array_equal(g.matrix_from_quat(qi.tolist()), Ri)
    # Lists of ints, nested lists and a zero quaternion take the batched path.
    np.testing.assert_array_equal(g.matrix_from_quat([1, 0, 0, 0]), np.eye(3))
    assert g.matrix_from_quat([[1.0, 0.0, 0.0, 0.0]] * 4).shape == (4, 3, 3)
    with np.errstate(divide="ignore", invalid="ignore"):
        assert np.isnan(g.matrix_from_quat([0.0, 0.0, 0.0, 0.0])).all()


def test_quat_from_matrix_of_a_long_batch_equals_its_items(rng):
    R = random_rotations(rng, 600).reshape(2, 300, 3, 3)
    q = g.quat_from_matrix(R)
    assert q.shape == (2, 300, 4)
    for i in (0, 1):
        np.testing.assert_array_equal(q[i], g.quat_from_matrix(R[i]))
    np.testing.assert_array_equal(q[1, 7], g.quat_from_matrix(R[1, 7]))
    assert g.quat_from_matrix(np.zeros((0, 3, 3))).shape == (0, 4)


def test_quaternion_double_cover(rng):
    q = rng.normal(size=(200, 4))
    np.testing.assert_allclose(g.matrix_from_quat(-q), g.matrix_from_quat(q), atol=EXACT)
    # Both signs come back as the same canonical quaternion with w >= 0.
    q_unit = q / np.linalg.norm(q, axis=-1, keepdims=True)
    canonical = np.where(q_unit[:, :1] < 0, -q_unit, q_unit)
    for s in (1.0, -1.0):
        back = g.quat_from_matrix(g.matrix_from_quat(s * q))
        np.testing.assert_allclose(back, canonical, atol=EXACT)


def test_quat_multiply_matches_matrix_product(rng):
    p = g.quat_from_matrix(random_rotations(rng, 200))
    q = g.quat_from_matrix(random_rotations(rng, 200))
    pq = g.quat_multiply(p, q)
    np.testing.assert_allclose(
        g.matrix_from_quat(pq), g.matrix_from_quat(p) @ g.matrix_from_quat(q), atol=EXACT
    )
    # Against scipy's composition, which uses the same (Hamilton) convention.
    scipy_pq = Rotation.from_quat(to_scalar_last(p)) * Rotation.from_quat(to_scalar_last(q))
    assert_same_rotation_quat(pq, to_scalar_first(scipy_pq.as_quat()), atol=EXACT)
    # Textbook values: i * j = k, j * i = -k.
    i, j, k = np.eye(4)[1:]
    np.testing.assert_array_equal(g.quat_multiply(i, j), k)
    np.testing.assert_array_equal(g.quat_multiply(j, i), -k)


def test_quat_conjugate_is_inverse(rng):
    q = g.quat_from_matrix(random_rotations(rng, 100))
    np.testing.assert_allclose(
        g.quat_multiply(q, g.quat_conjugate(q)), np.tile([1.0, 0, 0, 0], (100, 1)), atol=EXACT
    )
    np.testing.assert_allclose(
        g.matrix_from_quat(g.quat_conjugate(q)),
        np.swapaxes(g.matrix_from_quat(q), -1, -2),
        atol=EXACT,
    )


@pytest.mark.parametrize("regime", list(REGIMES))
def test_quat_rotvec_round_trip(rng, regime):
    w = regime_rotvecs(rng, regime)
    q = g.quat_from_rotvec(w)
    np.testing.assert_allclose(np.linalg.norm(q, axis=-1), 1.0, atol=EXACT)
    np.testing.assert_allclose(g.matrix_from_quat(q), g.so3_exp(w), atol=EXACT)
    back = g.quat_to_rotvec(q)
    err = np.linalg.norm(back - w, axis=-1)
    if regime == "tiny":
        assert np.max(err / np.linalg.norm(w, axis=-1)) <= 1e-13
    else:
        assert np.max(err) <= 1e-13


def test_quat_rotvec_matches_scipy(rng):
    w = random_rotvecs(rng, 300, 0.0, np.pi)
    q = g.quat_from_rotvec(w)
    np.testing.assert_allclose(q, to_scalar_first(Rotation.from_rotvec(w).as_quat()), atol=EXACT)
    np.testing.assert_allclose(g.quat_to_rotvec(q), Rotation.from_quat(
        to_scalar_last(q)).as_rotvec(), atol=LOOSE)
    # Non-unit and negated quaternions mean the same rotation.
    np.testing.assert_allclose(g.quat_to_rotvec(-2.5 * q), w, atol=LOOSE)


# ----------------------------------------------------------------------------------
# dual quaternions
# ----------------------------------------------------------------------------------
def test_dualquat_round_trip_and_unit_constraint(rng):
    T = random_transforms(rng, 200, scale=3.0)
    dq = g.dualquat_from_transform(T)
    assert dq.shape == (200, 8)
    np.testing.assert_allclose(np.linalg.norm(dq[:, :4], axis=-1), 1.0, atol=EXACT)
    np.testing.assert_allclose(np.einsum("ni,ni->n", dq[:, :4], dq[:, 4:]), 0.0, atol=EXACT)
    # Translations of size ~3: a few ulps of 3.
    np.testing.assert_allclose(g.transform_from_dualquat(dq), T, atol=1e-13)


def test_dualquat_from_quat_is_that_of_the_transform_and_broadcasts(rng):
    T = random_transforms(rng, 30, scale=3.0)
    q = g.quat_from_matrix(T[:, :3, :3])
    dq = g.dualquat_from_quat(q, T[:, :3, 3])
    np.testing.assert_array_equal(dq, g.dualquat_from_transform(T))
    pure = np.concatenate([np.zeros((30, 1)), T[:, :3, 3]], axis=1)
    np.testing.assert_allclose(dq[:, 4:], 0.5 * g.quat_multiply(pure, q), atol=EXACT * 3)
    # One rotation, many translations; the sign of q is kept.
    t = rng.normal(size=(4, 3))
    both = g.dualquat_from_quat(-q[0], t)
    assert both.shape == (4, 8)
    np.testing.assert_array_equal(both[:, :4], np.tile(-q[0], (4, 1)))
    np.testing.assert_allclose(both[2], g.dualquat_from_quat(-q[0], t[2]), atol=0)


def test_dualquat_multiply_matches_transform_product(rng):
    Ta = random_transforms(rng, 200, scale=2.0)
    Tb = random_transforms(rng, 200, scale=2.0)
    prod = g.dualquat_multiply(g.dualquat_from_transform(Ta), g.dualquat_from_transform(Tb))
    np.testing.assert_allclose(g.transform_from_dualquat(prod), Ta @ Tb, atol=1e-13)


def test_dualquat_conjugate_is_inverse(rng):
    T = random_transforms(rng, 100, scale=2.0)
    dq = g.dualquat_from_transform(T)
    np.testing.assert_allclose(
        g.transform_from_dualquat(g.dualquat_conjugate(dq)), g.se3_inverse(T), atol=1e-13
    )
    ident = g.dualquat_multiply(dq, g.dualquat_conjugate(dq))
    np.testing.assert_allclose(ident, np.tile(np.eye(8)[0], (100, 1)), atol=1e-13)


def test_transform_from_dualquat_normalises(rng):
    T = random_transforms(rng, 50, scale=2.0)
    dq = g.dualquat_from_transform(T)
    # A solver's output: arbitrary scale, and a dual part with a component along the
    # real part (which no unit dual quaternion has).
    scale = rng.uniform(0.2, 5.0, size=(50, 1))
    spoiled = scale * dq
    spoiled[:, 4:] += rng.normal(size=(50, 1)) * spoiled[:, :4]
    np.testing.assert_allclose(g.transform_from_dualquat(spoiled), T, atol=1e-13)
    # The sign of the whole dual quaternion does not matter either.
    np.testing.assert_allclose(g.transform_from_dualquat(-dq), T, atol=1e-13)


# ----------------------------------------------------------------------------------
# SE(3)
# ----------------------------------------------------------------------------------
def test_make_transform_and_inverse(rng):
    R = random_rotations(rng, 30)
    t = rng.normal(size=(30, 3))
    T = g.make_transform(R, t)
    np.testing.assert_array_equal(T[:, :3, :3], R)
    np.testing.assert_array_equal(T[:, :3, 3], t)
    np.testing.assert_array_equal(T[:, 3], np.tile([0.0, 0, 0, 1], (30, 1)))
    Ti = g.se3_inverse(T)
    np.testing.assert_allclose(Ti, np.linalg.inv(T), atol=EXACT)
    np.testing.assert_allclose(T @ Ti, np.broadcast_to(np.eye(4), T.shape), atol=EXACT)
    # Broadcasting: one rotation, many translations.
    assert g.make_transform(np.eye(3), t).shape == (30, 4, 4)


def test_se3_exp_matches_matrix_exponential(rng):
    xi = np.concatenate([random_rotvecs(rng, 30, 0.0, 3.0), rng.normal(size=(30, 3))], -1)
    # scipy's Pade expm of the 4x4 matrix form: an independent implementation.
    expected = np.stack([expm(M) for M in se3_hat(xi)])
    np.testing.assert_allclose(g.se3_exp(xi), expected, atol=LOOSE)


def test_se3_exp_pure_translation_is_exact(rng):
    v = rng.normal(size=(20, 3))
    xi = np.concatenate([np.zeros((20, 3)), v], -1)
    np.testing.assert_array_equal(g.se3_exp(xi)[:, :3, 3], v)


@pytest.mark.parametrize("regime", list(REGIMES))
def test_se3_log_exp_round_trip(rng, regime):
    n = 200
    xi = np.concatenate([regime_rotvecs(rng, regime, n), rng.normal(size=(n, 3))], -1)
    back = g.se3_log(g.se3_exp(xi))
    if regime == "tiny":
        np.testing.assert_allclose(back[:, :3], xi[:, :3], rtol=1e-13, atol=0)
    # v of size ~1 through V and V^-1, both with O(1) coefficients up to pi.
    np.testing.assert_allclose(back, xi, atol=1e-13)


@pytest.mark.parametrize("regime", list(REGIMES))
def test_se3_exp_log_round_trip(rng, regime):
    n = 200
    R = g.so3_exp(regime_rotvecs(rng, regime, n))
    T = g.make_transform(R, 2.0 * rng.normal(size=(n, 3)))
    np.testing.assert_allclose(g.se3_exp(g.se3_log(T)), T, atol=1e-13)


def test_se3_log_at_exactly_pi(rng):
    n = random_axes(rng, 20)
    R = 2.0 * n[:, :, None] * n[:, None, :] - np.eye(3)
    T = g.make_transform(R, rng.normal(size=(20, 3)))
    xi = g.se3_log(T)
    np.testing.assert_allclose(np.linalg.norm(xi[:, :3], axis=-1), np.pi, atol=EXACT)
    np.testing.assert_allclose(g.se3_exp(xi), T, atol=1e-13)


def test_se3_adjoint_identity(rng):
    T = random_transforms(rng, 50, scale=2.0)
    xi = rng.normal(size=(50, 6))
    Ad = g.se3_adjoint(T)
    assert Ad.shape == (50, 6, 6)
    lhs = np.einsum("nij,nj->ni", Ad, xi)
    rhs = se3_vee(T @ se3_hat(xi) @ g.se3_inverse(T))
    np.testing.assert_allclose(lhs, rhs, atol=1e-13)
    # The group form: exp(Ad(T) xi) = T exp(xi) T^-1.
    np.testing.assert_allclose(
        g.se3_exp(lhs), T @ g.se3_exp(xi) @ g.se3_inverse(T), atol=1e-12
    )
    # A homomorphism: Ad(T1 T2) = Ad(T1) Ad(T2), and Ad(T^-1) = Ad(T)^-1.
    T2 = random_transforms(rng, 50, scale=2.0)
    np.testing.assert_allclose(g.se3_adjoint(T @ T2), Ad @ g.se3_adjoint(T2), atol=1e-13)
    np.testing.assert_allclose(g.se3_adjoint(g.se3_inverse(T)), np.linalg.inv(Ad), atol=1e-12)
    # The block layout fixed by the conventions: [[R, 0], [hat(t) R, R]].
    np.testing.assert_array_equal(Ad[:, :3, 3:], 0.0)
    np.testing.assert_array_equal(Ad[:, :3, :3], T[:, :3, :3])


# ----------------------------------------------------------------------------------
# projection and checks
# ----------------------------------------------------------------------------------
def test_project_to_so3_returns_proper_rotations(rng):
    M = rng.normal(size=(200, 3, 3))
    R = g.project_to_so3(M)
    assert np.max(g.orthonormality_error(R)) <= EXACT
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=EXACT)


def test_project_to_so3_is_identity_on_rotations_and_removes_noise(rng):
    R = random_rotations(rng, 100)
    np.testing.assert_allclose(g.project_to_so3(R), R, atol=EXACT)
    # A symmetric perturbation is orthogonal to the tangent space at R to first
    # order (R S with S symmetric), so it is removed, up to second order.
    S = rng.normal(size=(100, 3, 3)) * 1e-6
    S = S + np.swapaxes(S, -1, -2)
    np.testing.assert_allclose(g.project_to_so3(R @ (np.eye(3) + S)), R, atol=1e-11)


def test_project_to_so3_fixes_a_reflection(rng):
    R1, R2 = random_rotations(rng, 2)
    # M = R1 diag(3, 2, -1) R2 has det < 0; its nearest orthogonal matrix is the
    # reflection R1 diag(1, 1, -1) R2, and its nearest rotation is R1 R2 (flip the
    # direction of the smallest singular value).
    M = R1 @ np.diag([3.0, 2.0, -1.0]) @ R2
    assert np.linalg.det(M) < 0
    R = g.project_to_so3(M)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=EXACT)
    np.testing.assert_allclose(R, R1 @ R2, atol=EXACT)
    # And it beats every nearby rotation in Frobenius distance.
    others = g.so3_exp(rng.normal(size=(500, 3)) * 1e-2) @ R
    best = np.linalg.norm(M - R)
    assert np.all(np.linalg.norm(M - others, axis=(-2, -1)) > best)
    # A pure reflection is mapped to a proper rotation too.
    assert np.linalg.det(g.project_to_so3(np.diag([1.0, 1.0, -1.0]))) > 0


def test_orthonormality_error_values(rng):
    assert np.max(g.orthonormality_error(random_rotations(rng, 50))) <= EXACT
    # diag(1, 1, 1.1): R R^T - I = diag(0, 0, 0.21).
    np.testing.assert_allclose(g.orthonormality_error(np.diag([1.0, 1.0, 1.1])), 0.21, rtol=1e-12)
    assert g.orthonormality_error(np.zeros((2, 5, 3, 3))).shape == (2, 5)
    assert g.orthonormality_error(np.zeros((0, 3, 3))).shape == (0,)


@pytest.mark.parametrize("n", [5, 63, 64, 300])
def test_orthonormality_error_is_the_same_for_few_and_many_matrices(rng, n):
    # Below 64 matrices one stacked product, from 64 on the row products: the same values.
    M = random_rotations(rng, n) + rng.normal(size=(n, 3, 3)) * rng.uniform(0, 1e-3, (n, 1, 1))
    expected = np.abs(np.einsum("nij,nkj->nik", M, M) - np.eye(3)).max(axis=(1, 2))
    np.testing.assert_allclose(g.orthonormality_error(M), expected, rtol=1e-12, atol=EXACT)


@pytest.mark.parametrize("n", [3, 70])
def test_orthonormality_error_of_overflowing_or_nan_matrices_fails_every_tolerance(n):
    # R R^T overflows (and its off-diagonal entries become inf - inf): no warning, and the
    # result is no number <= any tolerance.
    huge = np.tile(np.array([[1e200, -1e200, 0.0], [1e200, 1e200, 0.0], [0.0, 0.0, 1.0]]), (n, 1, 1))
    nan = np.tile(np.eye(3), (n, 1, 1))
    nan[:, 1, 2] = np.nan
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for M in (huge, nan):
            assert not np.any(g.orthonormality_error(M) <= 1.0)


# ----------------------------------------------------------------------------------
# batches, shapes, dtypes
# ----------------------------------------------------------------------------------
def _batch_cases(rng):
    """(function, batched arguments with leading shape (2, 3)) for every kernel."""
    R = random_rotations(rng, 6).reshape(2, 3, 3, 3)
    R2 = random_rotations(rng, 6).reshape(2, 3, 3, 3)
    w = random_rotvecs(rng, 6).reshape(2, 3, 3)
    # Make some elements sit in the special regimes, to check branch bookkeeping.
    w[0, 0] = 0.0
    w[0, 1] *= 1e-9 / np.linalg.norm(w[0, 1])
    w[1, 2] *= (np.pi - 1e-7) / np.linalg.norm(w[1, 2])
    R[1, 0] = g.so3_exp(w[1, 2])
    v = rng.normal(size=(2, 3, 3))
    xi = np.concatenate([w, v], -1)
    T = g.make_transform(R, v)
    T2 = g.make_transform(R2, rng.normal(size=(2, 3, 3)))
    q = rng.normal(size=(2, 3, 4))
    q2 = rng.normal(size=(2, 3, 4))
    dq = g.dualquat_from_transform(T)
    dq2 = g.dualquat_from_transform(T2)
    M = rng.normal(size=(2, 3, 3, 3))
    return [
        (g.hat, (v,)),
        (g.vee, (M,)),
        (g.so3_exp, (w,)),
        (g.so3_log, (R,)),
        (g.rotation_angle, (R,)),
        (g.se3_exp, (xi,)),
        (g.se3_log, (T,)),
        (g.make_transform, (R, v)),
        (g.se3_inverse, (T,)),
        (g.se3_adjoint, (T,)),
        (g.quat_from_matrix, (R,)),
        (g.matrix_from_quat, (q,)),
        (g.quat_multiply, (q, q2)),
        (g.quat_conjugate, (q,)),
        (g.quat_to_rotvec, (q,)),
        (g.quat_from_rotvec, (w,)),
        (g.dualquat_from_transform, (T,)),
        (g.dualquat_from_quat, (q, v)),
        (g.transform_from_dualquat, (dq,)),
        (g.dualquat_multiply, (dq, dq2)),
        (g.dualquat_conjugate, (dq,)),
        (g.project_to_so3, (M,)),
        (g.orthonormality_error, (M,)),
        (g.rotation_distance_deg, (R, R2)),
        (g.so3_right_jacobian, (w,)),
        (g.so3_right_jacobian_inverse, (w,)),
        (g.vec, (M,)),
        (g.unvec, (rng.normal(size=(2, 3, 9)),)),
    ]


def test_every_public_function_is_covered_by_the_batch_test():
    names = {f.__name__ for f, _ in _batch_cases(np.random.default_rng(0))}
    assert names == set(g.__all__)


@pytest.mark.parametrize("index", range(len(g.__all__)))
def test_batch_equals_one_by_one(index):
    rng = np.random.default_rng(1234)
    f, args = _batch_cases(rng)[index]
    batched = f(*args)
    assert batched.dtype == np.float64
    for i in range(2):
        for j in range(3):
            single = f(*(a[i, j] for a in args))
            # Element-wise kernels: the batch and the single call run the same
            # arithmetic; the SVD (LAPACK batching) may round differently.
            np.testing.assert_allclose(batched[i, j], single, atol=EXACT, err_msg=f.__name__)


def test_integer_input_gives_float64():
    assert g.so3_exp([0, 0, 1]).dtype == np.float64
    assert g.hat([1, 2, 3]).dtype == np.float64
    assert g.make_transform(np.eye(3, dtype=int), [1, 2, 3]).dtype == np.float64


@pytest.mark.parametrize(
    "f, bad, expected",
    [
        (g.so3_exp, np.zeros(4), "(..., 3)"),
        (g.so3_log, np.zeros((5, 4, 4)), "(..., 3, 3)"),
        (g.se3_log, np.zeros((5, 3, 3)), "(..., 4, 4)"),
        (g.se3_exp, np.zeros((2, 3)), "(..., 6)"),
        (g.matrix_from_quat, np.zeros(3), "(..., 4)"),
        (g.transform_from_dualquat, np.zeros(4), "(..., 8)"),
        (g.so3_right_jacobian, np.zeros(4), "(..., 3)"),
        (g.so3_right_jacobian_inverse, np.zeros((2, 2)), "(..., 3)"),
        (g.vec, np.zeros((4, 4)), "(..., 3, 3)"),
        (g.unvec, np.zeros((3, 3)), "(..., 9)"),
    ],
)
def test_shape_errors_name_argument_and_shapes(f, bad, expected):
    with pytest.raises(InvalidInputError) as info:
        f(bad)
    msg = str(info.value)
    assert expected in msg and str(bad.shape) in msg
    # The error is a ValueError too, so plain Python code can catch it.
    assert isinstance(info.value, ValueError)
