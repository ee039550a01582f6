"""Tests of selection.vector_quantization and selection.trajectory.

Conventions (the README's): eye-in-hand ``A_ij = inv(G_j) G_i``, ``B_ij = C_j inv(C_i)`` with
``G`` = gripper2base, ``C`` = target2cam, ``X`` = cam2gripper, so ``A X = X B``.
Errors of X (``axxb_testing.transform_errors``): the geodesic angle to the truth (degrees) and
the translation error (metres, the synthetic recording's unit; bounds are quoted in mm).
"""
from __future__ import annotations

import time

import numpy as np
import pytest

import axxb_cv
from axxb_cv import geometry as geo
from axxb_cv.errors import DegenerateMotionError, InvalidInputError
from axxb_cv.synthetic import parallel_axis_scene
from axxb_cv.synthetic import ContinuousTrajectory, continuous_trajectory
from axxb_cv.selection._vector_quantization import VectorQuantizationSelector, axis_embedding, candidate_motions

from axxb_testing import assert_transform_close, transform_errors

# The benchmark's experiment (benchmarks/bench_selection.py): 2,000 poses, every 4th (500) -> all 124,750 pairs as candidates.
N_POSES, STEP, N_SELECT, N_DRAWS = 2000, 4, 50, 20


def _unit(rng, n):
    v = rng.standard_normal((n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


# ----------------------------------------------------------------------------- trajectory

@pytest.mark.parametrize("seed", [0, 1, 2])
def test_trajectory_closes_the_loop_without_noise(seed):
    G, C, X = continuous_trajectory(300, rotation_noise=0.0, translation_noise=0.0, random_state=seed)
    Y = G @ X @ C                                    # target2base, the same at every pose
    # Products of three float64 transforms with lengths below 1 m: rounding ~1e-15.
    assert np.max(np.abs(Y - Y[0])) < 1e-12
    A, B, _ = candidate_motions(G, C)
    assert np.max(np.abs(A @ X - X @ B)) < 1e-12


def test_trajectory_is_continuous_and_turns_far():
    G, C, X = continuous_trajectory(N_POSES, random_state=0)
    assert isinstance(continuous_trajectory(5, random_state=0), ContinuousTrajectory)
    RG = G[:, :3, :3]
    step = np.degrees(geo.rotation_angle(np.swapaxes(RG[:-1], 1, 2) @ RG[1:]))
    span = np.degrees(geo.rotation_angle(np.swapaxes(RG[:, None], -1, -2) @ RG[None, ::50]))
    # Consecutive poses of the 2,000 differ by a fraction of a degree (at most 4 cycles per
    # recording of <= 45 deg amplitude: 2 pi * 4 * 0.79 rad / 2000 = 0.6 deg per component)...
    assert step.max() < 1.0
    # ... while the recording as a whole turns by tens of degrees.
    assert span.max() > 40.0
    # The camera keeps the target in front of it, at 0.55 +- 0.15 m (plus noise).
    depth = C[:, 2, 3]
    assert 0.39 < depth.min() and depth.max() < 0.71


def test_trajectory_noise_has_the_requested_size():
    clean = continuous_trajectory(N_POSES, rotation_noise=0.0, translation_noise=0.0, random_state=3)
    noisy = continuous_trajectory(N_POSES, rotation_noise=0.002, translation_noise=0.003, random_state=3)
    # Noise is drawn last: the path and X are the same.
    np.testing.assert_array_equal(clean.X_true, noisy.X_true)
    np.testing.assert_array_equal(clean.T_gripper2base, noisy.T_gripper2base)
    w = geo.so3_log(noisy.T_target2cam[:, :3, :3] @ np.swapaxes(clean.T_target2cam[:, :3, :3], 1, 2))
    dt = noisy.T_target2cam[:, :3, 3] - clean.T_target2cam[:, :3, 3]
    # 6,000 Gaussian samples each: the sample standard deviation is within 3 % (3.3 sigma).
    assert np.std(w) == pytest.approx(0.002, rel=0.03)
    assert np.std(dt) == pytest.approx(0.003, rel=0.03)


def test_trajectory_is_reproducible():
    a = continuous_trajectory(50, random_state=7)
    b = continuous_trajectory(50, random_state=np.random.default_rng(7))
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)
    c = continuous_trajectory(50, random_state=8)
    assert np.max(np.abs(a.X_true - c.X_true)) > 1e-3


@pytest.mark.parametrize("kwargs, word", [
    ({"n_poses": 2}, "n_poses"),
    ({"n_poses": 10.0}, "n_poses"),
    ({"n_poses": True}, "n_poses"),
    ({"rotation_amplitude_deg": -1.0}, "rotation_amplitude_deg"),
    ({"rotation_amplitude_deg": (10.0, 20.0)}, "rotation_amplitude_deg"),
    ({"cycles": (3.0, 1.0)}, "cycles"),
    ({"cycles": (1.0, 2.0, 3.0)}, "cycles"),
    ({"rotation_noise": float("nan")}, "rotation_noise"),
    ({"translation_noise": -0.1}, "translation_noise"),
    ({"robot_rotation_noise": float("inf")}, "robot_rotation_noise"),
])
def test_trajectory_rejects_bad_arguments(kwargs, word):
    args = {"n_poses": 10, **kwargs}
    with pytest.raises(InvalidInputError, match=word):
        continuous_trajectory(**args)


# ----------------------------------------------------------------------------- candidates

def test_candidate_motions_match_the_definition():
    G, C, _ = continuous_trajectory(41, random_state=4)
    A, B, pairs = candidate_motions(G, C, step=4)
    # Poses 0, 4, ..., 40: 11 poses, 55 pairs, indexed in the original recording.
    assert A.shape == B.shape == (55, 4, 4)
    assert pairs.shape == (55, 2) and set(np.unique(pairs)) == set(range(0, 41, 4))
    for k in (0, 17, 54):
        i, j = pairs[k]
        np.testing.assert_allclose(A[k], np.linalg.inv(G[j]) @ G[i], atol=1e-13)
        np.testing.assert_allclose(B[k], C[j] @ np.linalg.inv(C[i]), atol=1e-13)
    Ac, _, pc = candidate_motions(G, C, step=4, pairs="consecutive")
    np.testing.assert_array_equal(pc, np.column_stack([np.arange(0, 40, 4), np.arange(4, 41, 4)]))
    assert len(Ac) == 10


def test_candidate_motions_of_the_experiment_count():
    G, C, _ = continuous_trajectory(N_POSES, random_state=0)
    A, B, pairs = candidate_motions(G, C, step=STEP)
    assert len(A) == len(B) == len(pairs) == 500 * 499 // 2 == 124_750


@pytest.mark.parametrize("step", [0, -1, 1.5, True])
def test_candidate_motions_reject_bad_step(step):
    G, C, _ = continuous_trajectory(10, random_state=0)
    with pytest.raises(InvalidInputError, match="step"):
        candidate_motions(G, C, step=step)


def test_candidate_motions_reject_unequal_lengths():
    G, C, _ = continuous_trajectory(10, random_state=0)
    with pytest.raises(InvalidInputError, match="same number"):
        candidate_motions(G, C[:9])


# ----------------------------------------------------------------------------- embedding

def test_axis_embedding_is_sign_invariant_and_isometric():
    rng = np.random.default_rng(0)
    n, m = _unit(rng, 1000), _unit(rng, 1000)
    np.testing.assert_array_equal(axis_embedding(n), axis_embedding(-n))
    # |e(n) - e(m)| = |n n^T - m m^T|_F = sqrt(2) sin(angle between the lines).
    d = np.linalg.norm(axis_embedding(n) - axis_embedding(m), axis=1)
    sin = np.linalg.norm(np.cross(n, m), axis=1)
    np.testing.assert_allclose(d, np.sqrt(2.0) * sin, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(axis_embedding(n), axis=1), 1.0, atol=1e-14)


# ----------------------------------------------------------------------------- the benchmark's claims
# The selector was tuned on the recordings of benchmarks/bench_selection.py, seeds 0-11 (the
# first recording is seed 0; seeds 12-29 were looked at for the choice of the residual
# fraction).  The accuracy claims (statistical, marked slow) run on held-out recordings: seed
# 1000 (selector seed 1000, random draws from seed 1001) and seeds 200-211; the other tests
# of the experiment stay on the first recording.
HELD_OUT_RECORDING = 1000


def _experiment(seed, timed=False):
    """Recording ``seed``, its 124,750 candidates and the selection (random_state=seed) on them."""
    G, C, X_true = continuous_trajectory(N_POSES, rotation_noise=0.002, translation_noise=0.002,
                                         random_state=seed)
    A, B, pairs = candidate_motions(G, C, step=STEP)
    if timed:
        VectorQuantizationSelector(N_SELECT, random_state=seed).fit(A[:2000], B[:2000])   # warm-up
    t0 = time.perf_counter()
    sel = VectorQuantizationSelector(N_SELECT, random_state=seed).fit(A, B, pairs)
    seconds = time.perf_counter() - t0
    return {"G": G, "C": C, "X": X_true, "A": A, "B": B, "pairs": pairs, "sel": sel,
            "seconds": seconds, "seed": seed}


@pytest.fixture(scope="module")
def experiment():
    """The first recording (seed 0), its 124,750 candidates and the selection on them."""
    return _experiment(0, timed=True)


@pytest.fixture(scope="module")
def held_out_experiment():
    """The same experiment on a recording the selector was not tuned on."""
    return _experiment(HELD_OUT_RECORDING)


def _consecutive(e):
    """The first 50 consecutive motions in temporal order: (0, 4), (4, 8), ..., (196, 200)."""
    Ac, Bc, _ = candidate_motions(e["G"], e["C"], step=STEP, pairs="consecutive")
    return Ac[:N_SELECT], Bc[:N_SELECT]


@pytest.mark.slow
def test_selected_motions_beat_consecutive_motions(held_out_experiment):
    e = held_out_experiment
    A, B, X_true, s = e["A"], e["B"], e["X"], e["sel"].selected_
    assert 45 <= len(s) <= N_SELECT          # "about 50"
    err_sel = transform_errors(axxb_cv.solve_axxb(A[s], B[s], method="park"), X_true)
    err_con = transform_errors(axxb_cv.solve_axxb(*_consecutive(e), method="park"), X_true)
    print(f"\npark: selected {err_sel}, consecutive {err_con}")
    # The target: at least twice as accurate (measured on the held-out recording: 83x in
    # rotation, 60x in translation; 35x and 29x on the first recording, seed 0).
    assert err_sel[0] * 2.0 <= err_con[0]
    assert err_sel[1] * 2.0 <= err_con[1]


@pytest.mark.parametrize("method", ["tsai", "daniilidis"])
def test_consecutive_motions_defeat_other_methods_that_the_selection_serves(experiment, method):
    # The consecutive motions turn by ~0.5 deg each: below Tsai's 17.25 deg floor, and too
    # little for Daniilidis' null space to survive the noise; both raise here (Daniilidis on
    # 7 of the benchmark's 16 recordings, and not on the held-out recording 1000), while both
    # solve from the selected motions.  A fact about the first recording, seed 0.
    e = experiment
    s = e["sel"].selected_
    assert np.all(np.isfinite(axxb_cv.solve_axxb(e["A"][s], e["B"][s], method=method)))
    with pytest.raises(DegenerateMotionError):
        axxb_cv.solve_axxb(*_consecutive(e), method=method)


@pytest.mark.slow
@pytest.mark.parametrize("method", ["park", "daniilidis"])
def test_selected_motions_beat_random_draws(held_out_experiment, method):
    e = held_out_experiment
    A, B, X_true, s = e["A"], e["B"], e["X"], e["sel"].selected_
    err_sel = transform_errors(axxb_cv.solve_axxb(A[s], B[s], method=method), X_true)
    rng = np.random.default_rng(e["seed"] + 1)
    draws = [rng.choice(len(A), size=N_SELECT, replace=False) for _ in range(N_DRAWS)]
    err_rnd = np.median([transform_errors(axxb_cv.solve_axxb(A[d], B[d], method=method), X_true)
                         for d in draws], axis=0)
    print(f"\n{method}: selected {err_sel}, random median {tuple(err_rnd)}")
    # The target: more accurate than the median of 20 random draws.  Measured on the held-out
    # recording: 1.83x (rotation) and 3.20x (translation) with Park, 2.46x and 3.67x with
    # Daniilidis.  It is not guaranteed on every recording (one noise draw each): over the 12
    # held-out recordings 200-211 of benchmarks/bench_selection.py the rotation error is
    # lower on all 12 and the translation error on 11 (Park), so the test fixes one
    # recording, and the test below bounds the counts.
    assert err_sel[0] < err_rnd[0]
    assert err_sel[1] < err_rnd[1]


VQ_HELD_OUT = range(200, 212)


@pytest.mark.slow
def test_selection_beats_random_and_consecutive_on_held_out_recordings():
    # benchmarks/bench_selection.py's targets on the 12 held-out recordings 200-211 (Park):
    # more accurate than the median of 20 random draws on at least 5 of every 6 recordings,
    # in rotation and in translation, and at least 2x more accurate than the consecutive
    # motions on every one.  Bounds a tolerance below the measured ones: 12/12 and 11/12
    # seeds better than random, geometric-mean ratios random / selected 2.46 and 2.31,
    # >= 2x consecutive on 12/12 in both.
    wins, con, ratios = np.zeros(2, dtype=int), np.zeros(2, dtype=int), []
    for seed in VQ_HELD_OUT:
        G, C, X_true = continuous_trajectory(N_POSES, rotation_noise=0.002, translation_noise=0.002,
                                             random_state=seed)
        A, B, pairs = candidate_motions(G, C, step=STEP)
        s = VectorQuantizationSelector(N_SELECT, random_state=seed).fit(A, B, pairs).selected_
        err = np.array(transform_errors(axxb_cv.solve_axxb(A[s], B[s], method="park"), X_true))
        rng = np.random.default_rng(10_000 + seed)
        rnd = np.median([transform_errors(axxb_cv.solve_axxb(A[d], B[d], method="park"), X_true)
                         for d in (rng.choice(len(A), N_SELECT, replace=False) for _ in range(N_DRAWS))],
                        axis=0)
        Ac, Bc, _ = candidate_motions(G, C, step=STEP, pairs="consecutive")
        err_con = np.array(transform_errors(axxb_cv.solve_axxb(Ac[:N_SELECT], Bc[:N_SELECT], method="park"),
                                            X_true))
        wins += err < rnd
        con += 2.0 * err <= err_con
        ratios.append(rnd / err)
    g = np.exp(np.mean(np.log(ratios), axis=0))
    print(f"\nwins vs random {wins}, >= 2x consecutive {con}, geometric-mean ratio {g}")
    assert np.all(wins >= 10) and np.all(g >= 2.0), (wins, g)
    assert np.all(con >= 11), con


def test_selection_is_fast(experiment):
    # The target is under 2 s on 124,750 candidates (single-threaded BLAS); it takes about
    # 1 s on a 2-core machine shared with other work (benchmarks/bench_selection.py).  4 s
    # leaves room for a busier one.
    assert experiment["seconds"] < 4.0


def test_fitted_attributes_are_consistent(experiment):
    e = experiment
    sel, A, pairs = e["sel"], e["A"], e["pairs"]
    s = sel.selected_
    m = len(A)
    assert len(np.unique(s)) == len(s)
    assert sel.labels_.shape == sel.eligible_mask_.shape == sel.rotation_angles_deg_.shape == (m,)
    assert np.all(sel.eligible_mask_[s])
    # At most max_per_cluster = 2 motions per cell (so at least 25 cells), disjoint poses,
    # axes at least 2 deg apart (90 for the first).
    assert np.bincount(sel.labels_[s]).max() <= 2
    assert len(np.unique(sel.labels_[s])) >= len(s) // 2
    assert len(np.unique(pairs[s])) == 2 * len(s)
    assert sel.separation_deg_[0] == 90.0 and np.all(sel.separation_deg_[1:] >= 2.0)
    # -1 exactly for rotations below min_angle_deg = 5; cells index the centres.
    np.testing.assert_array_equal(sel.labels_ == -1, sel.rotation_angles_deg_ < 5.0)
    assert sel.n_clusters_ == len(sel.cluster_centers_) == N_SELECT
    assert sel.labels_.max() == sel.n_clusters_ - 1
    np.testing.assert_allclose(np.linalg.norm(sel.cluster_centers_, axis=1), 1.0, atol=1e-12)
    # Each centre is near the axes of its cell: the mean |cos| to members is large (cells of
    # 50 words on the occupied part of the sphere are ~10-20 deg across).
    w = geo.so3_log(A[s, :3, :3])
    cos = np.abs(np.einsum("ka,ka->k", w / np.linalg.norm(w, axis=1, keepdims=True),
                           sel.cluster_centers_[sel.labels_[s]]))
    assert np.min(cos) > np.cos(np.radians(30.0))
    # The residual screening keeps a tenth of the eligible candidates (the most consistent
    # with X from all of them), and each selected motion is one of the 60 largest rotations
    # its cell's kept members offer to the greedy choice.
    assert np.all(sel.consistent_mask_[s]) and not np.any(sel.consistent_mask_ & ~sel.eligible_mask_)
    assert sel.consistent_mask_.sum() == int(np.ceil(0.1 * sel.eligible_mask_.sum()))
    for k in s:
        members = sel.consistent_mask_ & (sel.labels_ == sel.labels_[k])
        assert np.sum(sel.rotation_angles_deg_[members] > sel.rotation_angles_deg_[k]) < 60


def test_selection_is_reproducible_and_select_returns_the_motions(experiment):
    e = experiment
    A, B, pairs = e["A"][:20000], e["B"][:20000], e["pairs"][:20000]
    a = VectorQuantizationSelector(30, random_state=5).fit(A, B, pairs)
    b = VectorQuantizationSelector(30, random_state=np.random.default_rng(5))
    As, Bs = b.select(A, B, pairs)
    np.testing.assert_array_equal(a.selected_, b.selected_)
    np.testing.assert_array_equal(a.labels_, b.labels_)
    np.testing.assert_array_equal(As, A[a.selected_])
    np.testing.assert_array_equal(Bs, B[a.selected_])


# ----------------------------------------------------------------------------- invariances

@pytest.fixture(scope="module")
def small():
    """A shorter recording: 600 poses, every 4th, 11,175 candidates."""
    G, C, X = continuous_trajectory(600, random_state=11)
    A, B, pairs = candidate_motions(G, C, step=4)
    return G, C, X, A, B, pairs


def test_selection_does_not_depend_on_the_length_unit(small):
    _, _, _, A, B, pairs = small
    mm_A, mm_B = A.copy(), B.copy()
    mm_A[:, :3, 3] *= 1000.0
    mm_B[:, :3, 3] *= 1000.0
    a = VectorQuantizationSelector(20, random_state=0).fit(A, B, pairs)
    b = VectorQuantizationSelector(20, random_state=0).fit(mm_A, mm_B, pairs)
    np.testing.assert_array_equal(a.selected_, b.selected_)


def test_inverted_motions_fall_into_the_same_cells(small):
    # (A^-1, B^-1) is a valid motion too (A^-1 X = X B^-1) with axis -n: the cells are
    # cells of lines, so inverting half of the candidates leaves them as they are.  Only the
    # lever arms change (R_X t_B becomes -R_A^T R_X t_B: an error of R_X reaches the
    # translation of the inverted motion differently), so the choice may differ by a motion
    # or two (measured: 19 of 20 the same) and the predicted error hardly at all.
    _, _, _, A, B, pairs = small
    flip = np.arange(len(A)) % 2 == 1
    A2, B2 = A.copy(), B.copy()
    A2[flip], B2[flip] = geo.se3_inverse(A[flip]), geo.se3_inverse(B[flip])
    a = VectorQuantizationSelector(20, random_state=0, residual_fraction=1.0).fit(A, B, pairs)
    b = VectorQuantizationSelector(20, random_state=0, residual_fraction=1.0).fit(A2, B2, pairs)
    np.testing.assert_array_equal(a.labels_, b.labels_)
    assert len(np.intersect1d(a.selected_, b.selected_)) >= 17
    np.testing.assert_allclose(a.predicted_error_, b.predicted_error_, rtol=0.02)
    # With the residual screening, the pilot X's translation (a least-squares fit of the
    # translation equations, which inversion changes away from the true X) ranks the
    # candidates slightly differently: the kept sets agree on more than 90 % (measured 96 %),
    # and the predicted errors of the two choices within 5 % (measured 0.5 %).
    a = VectorQuantizationSelector(20, random_state=0).fit(A, B, pairs)
    b = VectorQuantizationSelector(20, random_state=0).fit(A2, B2, pairs)
    assert np.sum(a.consistent_mask_ & b.consistent_mask_) > 0.9 * np.sum(a.consistent_mask_)
    np.testing.assert_allclose(a.predicted_error_, b.predicted_error_, rtol=0.05)


def test_noise_free_selection_gives_the_exact_X():
    G, C, X = continuous_trajectory(400, rotation_noise=0.0, translation_noise=0.0, random_state=2)
    A, B, pairs = candidate_motions(G, C, step=4)
    sel = VectorQuantizationSelector(20, random_state=0).fit(A, B, pairs)
    # Exact data: every candidate is consistent to rounding, none is rejected as an outlier.
    angle = sel.rotation_angles_deg_
    np.testing.assert_array_equal(sel.eligible_mask_, (angle >= 5.0) & (angle <= 150.0))
    X_hat = axxb_cv.solve_axxb(A[sel.selected_], B[sel.selected_], method="park")
    assert_transform_close(X_hat, X, rot_deg=1e-9, trans=1e-12)   # 1e-9 deg, 1e-9 mm


def test_outlier_poses_are_never_selected(small):
    # 6 of 150 camera poses replaced by gross errors (a flipped PnP solution is tens of
    # degrees off): their motions disagree with the robot's in angle and pitch.
    G, C, X, _, _, _ = small
    rng = np.random.default_rng(3)
    kept = np.arange(0, len(G), 4)
    bad = rng.choice(kept, size=6, replace=False)
    C_bad = C.copy()
    C_bad[bad, :3, :3] = geo.so3_exp(np.radians(20.0) * _unit(rng, 6)) @ C[bad, :3, :3]
    C_bad[bad, :3, 3] += 0.05 * _unit(rng, 6)
    A, B, pairs = candidate_motions(G, C_bad, step=4)
    sel = VectorQuantizationSelector(30, random_state=0).fit(A, B, pairs)
    touched = np.isin(pairs, bad).any(axis=1)
    assert not np.any(touched[sel.selected_])
    # Most (> 90 %) of the corrupted candidates are rejected outright by the consistency test.
    assert np.mean(sel.eligible_mask_[touched & (sel.rotation_angles_deg_ >= 5.0)]) < 0.1
    # As without outliers (noise 2 mrad, 2 mm): 0.3 deg, 5 mm.
    assert_transform_close(axxb_cv.solve_axxb(A[sel.selected_], B[sel.selected_]), X, rot_deg=0.3,
                           trans=5e-3)


def test_without_pairs_the_recording_pairs_are_recognised(small):
    # All pairs of the 150 subsampled poses in cv2's order: recognised (as indices of those
    # poses), so the selection is the one made with the pairs given.
    _, _, X, A, B, pairs = small
    sel = VectorQuantizationSelector(20, random_state=0).fit(A, B)
    np.testing.assert_array_equal(sel.pairs_, pairs // 4)
    np.testing.assert_array_equal(sel.selected_, VectorQuantizationSelector(20, random_state=0).fit(A, B, pairs).selected_)
    assert len(sel.selected_) == 20
    assert np.all(sel.separation_deg_[1:] >= 2.0)
    assert_transform_close(axxb_cv.solve_axxb(A[sel.selected_], B[sel.selected_]), X, rot_deg=0.3,
                           trans=5e-3)   # 0.3 deg, 5 mm


def test_max_per_cluster_allows_several_motions_per_cell(small):
    _, _, _, A, B, pairs = small
    sel = VectorQuantizationSelector(20, random_state=0, max_per_cluster=20).fit(A, B, pairs)
    assert len(sel.selected_) == 20
    assert len(np.unique(sel.labels_[sel.selected_])) < 20


# ----------------------------------------------------------------------------- degenerate data

def test_parallel_axes_raise():
    scene = parallel_axis_scene(40, rotation_noise=0.0, translation_noise=0.0, random_state=0)
    A, B, pairs = candidate_motions(scene.T_gripper2base, scene.T_target2cam)
    with pytest.raises(DegenerateMotionError, match="within .* deg of one line"):
        VectorQuantizationSelector(10, random_state=0).fit(A, B, pairs)


def test_small_rotations_raise():
    G, C, _ = continuous_trajectory(200, rotation_amplitude_deg=0.5, random_state=0)
    A, B, pairs = candidate_motions(G, C, step=4)
    with pytest.raises(DegenerateMotionError, match=r"only 0 of 1225 candidate motions rotate between 5"):
        VectorQuantizationSelector(10, random_state=0).fit(A, B, pairs)


def test_pose_limit_is_named_when_it_is_what_prevents_a_second_motion():
    # Three poses: every two of the three motions share a pose.
    G, C, _ = continuous_trajectory(3, rotation_noise=0.0, translation_noise=0.0,
                                    cycles=(0.5, 0.5), random_state=0)
    A, B, pairs = candidate_motions(G, C)
    with pytest.raises(DegenerateMotionError, match="max_pose_uses=1"):
        VectorQuantizationSelector(3, random_state=0, min_angle_deg=0.1).fit(A, B, pairs)
    sel = VectorQuantizationSelector(3, random_state=0, min_angle_deg=0.1, max_pose_uses=2).fit(A, B, pairs)
    assert len(sel.selected_) >= 2


# ----------------------------------------------------------------------------- bad input

@pytest.mark.parametrize("params, word", [
    ({"n_clusters": 1}, "n_clusters"),
    ({"n_clusters": 2.5}, "n_clusters"),
    ({"n_clusters": True}, "n_clusters"),
    ({"min_angle_deg": 30.0, "max_angle_deg": 20.0}, "min_angle_deg"),
    ({"max_angle_deg": 200.0}, "max_angle_deg"),
    ({"consistency_sigmas": 0.0}, "consistency_sigmas"),
    ({"min_separation_deg": -1.0}, "min_separation_deg"),
    ({"max_per_cluster": 0}, "max_per_cluster"),
    ({"max_pose_uses": 0}, "max_pose_uses"),
    ({"max_fit_samples": 5}, "max_fit_samples"),
    ({"n_init": 0}, "n_init"),
    ({"pool_per_cluster": 0}, "pool_per_cluster"),
    ({"residual_fraction": 0.0}, "residual_fraction"),
    ({"residual_fraction": 1.5}, "residual_fraction"),
])
def test_bad_parameters_raise_at_fit(small, params, word):
    _, _, _, A, B, _ = small
    sel = VectorQuantizationSelector(**{"n_clusters": 10, **params})   # __init__ only stores
    with pytest.raises(InvalidInputError, match=word):
        sel.fit(A[:100], B[:100])


def test_bad_motions_raise(small):
    _, _, _, A, B, pairs = small
    with pytest.raises(InvalidInputError, match="same number of motions; got A: 100, B: 99"):
        VectorQuantizationSelector(10).fit(A[:100], B[:99])
    B_nan = B[:100].copy()
    B_nan[7, 0, 3] = np.nan
    with pytest.raises(InvalidInputError, match=r"B"):
        VectorQuantizationSelector(10).fit(A[:100], B_nan)
    with pytest.raises(InvalidInputError, match=r"pairs has shape \(99, 2\); expected \(100, 2\)"):
        VectorQuantizationSelector(10).fit(A[:100], B[:100], pairs[:99])
    with pytest.raises(InvalidInputError, match="integer"):
        VectorQuantizationSelector(10).fit(A[:100], B[:100], pairs[:100].astype(float))
    neg = pairs[:100].copy()
    neg[3, 1] = -1
    with pytest.raises(InvalidInputError, match=r"pairs\[3\]"):
        VectorQuantizationSelector(10).fit(A[:100], B[:100], neg)


# ----------------------------------------------------------------------------- information-based
# InformationSelector: the same candidates and cells, the motions chosen greedily by the
# determinant of M = sum (I - R_A)^T (I - R_A).  Its defaults were chosen on the recordings of
# seeds 0-9 (benchmarks/bench_selection_information.py); the accuracy test runs on the held-out
# recordings 100-109, which the benchmark reports separately.
from axxb_cv.selection import InformationSelector  # noqa: E402
from axxb_cv.selection._information import motion_information  # noqa: E402

INFO_HELD_OUT = range(100, 110)
INFO_DRAWS = 10


def test_motion_information_is_the_textbook_form():
    # (I - R)^T (I - R) = 2 (1 - cos theta) (I - n n^T) for a rotation by theta about n.
    rng = np.random.default_rng(0)
    n = _unit(rng, 20)
    theta = rng.uniform(0.1, 3.0, 20)
    M = motion_information(geo.so3_exp(theta[:, None] * n))
    expected = (2.0 * (1.0 - np.cos(theta)))[:, None, None] * (np.eye(3) - n[:, :, None] * n[:, None, :])
    np.testing.assert_allclose(M, expected, atol=1e-12)
    np.testing.assert_allclose(M @ n[:, :, None], 0.0, atol=1e-12)   # nothing about the own axis


def test_information_selection_carries_more_information(experiment):
    # Noise-free facts of the selected geometry on the first recording (seed 0): the
    # trace of M^-1 (the summed variance of X's rotation and, up to the noise ratio, of its
    # translation, for Park) is below half that of the best of 20 random draws (measured
    # 0.37 against 0.76), and log det M above VQ's (6.9 against 6.6).
    e = experiment
    A, B, pairs = e["A"], e["B"], e["pairs"]
    t0 = time.perf_counter()
    sel = InformationSelector(N_SELECT, random_state=0).fit(A, B, pairs)
    seconds = time.perf_counter() - t0
    s = sel.selected_
    Mi = motion_information(A)
    trace_inv = lambda idx: float(np.trace(np.linalg.inv(Mi[idx].sum(axis=0))))   # noqa: E731
    rng = np.random.default_rng(1)
    best_random = min(trace_inv(rng.choice(len(A), N_SELECT, replace=False)) for _ in range(20))
    assert trace_inv(s) < 0.5 * best_random
    assert np.linalg.slogdet(sel.information_)[1] > np.linalg.slogdet(Mi[e["sel"].selected_].sum(axis=0))[1]
    np.testing.assert_allclose(sel.information_, Mi[s].sum(axis=0), atol=1e-12)
    # The constraints: distinct motions, disjoint poses, axes at least 2 deg apart, eligible only.
    assert len(s) == N_SELECT and len(np.unique(s)) == len(s)
    assert len(np.unique(pairs[s])) == 2 * len(s)
    assert sel.separation_deg_[0] == 90.0 and np.all(sel.separation_deg_[1:] >= 2.0)
    assert np.all(sel.eligible_mask_[s])
    # log det is submodular: the greedy gains never increase.
    assert np.all(np.diff(sel.gains_) <= 1e-9)
    # Under 2 s on 124,750 candidates (about 0.35 s on a quiet 2-core machine; 4 s leaves room
    # for a busy one).
    assert seconds < 4.0


def test_information_selection_recognises_the_pairs_and_serves_calibrate_hand_eye(small):
    G, C, X, A, B, pairs = small
    given = InformationSelector(20, random_state=0).fit(A, B, pairs)
    found = InformationSelector(20, random_state=0).fit(A, B)
    # All pairs of the 150 subsampled poses in cv2's order: recognised, indices of those poses.
    np.testing.assert_array_equal(found.pairs_, pairs // 4)
    np.testing.assert_array_equal(found.selected_, given.selected_)
    result = axxb_cv.calibrate_hand_eye(G[::4], C[::4], method="park", select=InformationSelector(random_state=0))
    kept = result.extras["selection"]["inlier_pairs"]
    assert len(kept) == 50 and len(np.unique(kept)) == 100
    assert_transform_close(result.X, X, rot_deg=0.3, trans=5e-3)   # noise 2 mrad, 2 mm


@pytest.mark.parametrize("params, word", [
    ({"n_select": 1}, "n_select"),
    ({"pool_per_cluster": 0}, "pool_per_cluster"),
    ({"n_clusters": 0}, "n_clusters"),
    ({"min_angle_deg": 30.0, "max_angle_deg": 20.0}, "min_angle_deg"),
    ({"max_pose_uses": 0}, "max_pose_uses"),
])
def test_information_selector_bad_parameters_raise_at_fit(small, params, word):
    _, _, _, A, B, _ = small
    with pytest.raises(InvalidInputError, match=word):
        InformationSelector(**{"n_select": 10, **params}).fit(A[:100], B[:100])


def test_information_selector_parallel_axes_raise():
    scene = parallel_axis_scene(40, rotation_noise=0.0, translation_noise=0.0, random_state=0)
    A, B, pairs = candidate_motions(scene.T_gripper2base, scene.T_target2cam)
    with pytest.raises(DegenerateMotionError, match="no second one"):
        InformationSelector(10, random_state=0).fit(A, B, pairs)


@pytest.mark.slow
def test_information_selection_beats_random_and_consecutive_on_held_out_recordings():
    # The targets: 50 selected motions more accurate (Park) than the mean of 50 random candidates
    # on >= 9 of 10 recordings and >= 2x more accurate than 50 consecutive motions on all, in
    # rotation and translation.  One recording is one draw of the noise, and the benchmark's
    # re-draws put the chance of winning one comparison at ~0.9, so the bounds here are a
    # tolerance below the measured ones: 8 of 10 and a geometric-mean ratio of 1.4 (measured on
    # these recordings: 10/10 and 10/10, ratios 2.61 and 2.25; >= 2x consecutive on 10/10).  A
    # selection no better than random fails both.
    wins, con, ratios = np.zeros(2, dtype=int), np.zeros(2, dtype=int), []
    for seed in INFO_HELD_OUT:
        G, C, X_true = continuous_trajectory(N_POSES, rotation_noise=0.002, translation_noise=0.002,
                                             random_state=seed)
        A, B, pairs = candidate_motions(G, C, step=STEP)
        s = InformationSelector(N_SELECT, random_state=seed).fit(A, B, pairs).selected_
        err = np.array(transform_errors(axxb_cv.solve_axxb(A[s], B[s], method="park"), X_true))
        rng = np.random.default_rng(10_000 + seed)
        rnd = np.mean([transform_errors(axxb_cv.solve_axxb(A[d], B[d], method="park"), X_true)
                       for d in (rng.choice(len(A), N_SELECT, replace=False) for _ in range(INFO_DRAWS))],
                      axis=0)
        Ac, Bc, _ = candidate_motions(G, C, step=STEP, pairs="consecutive")
        err_con = np.array(transform_errors(axxb_cv.solve_axxb(Ac[:N_SELECT], Bc[:N_SELECT], method="park"),
                                            X_true))
        wins += err < rnd
        con += 2.0 * err <= err_con
        ratios.append(rnd / err)
    g = np.exp(np.mean(np.log(ratios), axis=0))
    print(f"\nwins vs random {wins}, >= 2x consecutive {con}, geometric-mean ratio {g}")
    assert np.all(wins >= 8) and np.all(g >= 1.4), (wins, g)
    assert np.all(con >= 9), con


# ----------------------------------------------------------------------------- residual screening
def test_residual_screening_keeps_the_motions_measured_best(small):
    from axxb_cv.selection._pipeline import pilot_x

    G, C, X, A, B, pairs = small
    off = VectorQuantizationSelector(20, random_state=0, residual_fraction=1.0).fit(A, B, pairs)
    np.testing.assert_array_equal(off.consistent_mask_, off.eligible_mask_)
    on = VectorQuantizationSelector(20, random_state=0, residual_fraction=0.2).fit(A, B, pairs)
    e = on.eligible_mask_
    assert on.consistent_mask_.sum() == int(np.ceil(0.2 * e.sum()))
    assert not np.any(on.consistent_mask_ & ~e)
    # The kept candidates are those whose gripper and camera motions agree best under the
    # true X too (the pilot X from all candidates is close to it): their rotation residuals
    # are smaller than those of the candidates left out, by more than a factor 1.5 (median;
    # measured 1.78).
    res = np.linalg.norm(geo.so3_log(A[:, :3, :3] @ X[:3, :3] @ np.swapaxes(B[:, :3, :3], 1, 2)
                                     @ X[:3, :3].T), axis=1)
    assert np.median(res[on.consistent_mask_]) * 1.5 < np.median(res[e & ~on.consistent_mask_])
    # The pilot: Park's two stages, exact on exact motions.
    G0, C0, X0 = continuous_trajectory(200, rotation_noise=0.0, translation_noise=0.0, random_state=4)
    A0, B0, _ = candidate_motions(G0, C0, step=4)
    R, t = pilot_x(A0, B0, geo.so3_log(A0[:, :3, :3]), geo.so3_log(B0[:, :3, :3]))
    assert_transform_close(geo.make_transform(R, t), X0, rot_deg=1e-9, trans=1e-12)


def test_residual_screening_is_skipped_when_the_candidates_do_not_determine_x():
    from axxb_cv.selection._pipeline import pilot_x

    scene = parallel_axis_scene(40, rotation_noise=0.0, translation_noise=0.0, random_state=0)
    A, B, _ = candidate_motions(scene.T_gripper2base, scene.T_target2cam)
    assert pilot_x(A, B, geo.so3_log(A[:, :3, :3]), geo.so3_log(B[:, :3, :3])) is None
