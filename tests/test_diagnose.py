"""axxb_cv.selection.diagnose (what motions can and cannot determine) and calibrate_hand_eye(select=...).

Synthetic cases with a known answer (parallel axes, planar motion, a spindle, pure translations,
small rotations, an outlier pose, a unit mix-up, shuffled pairs), then four real datasets:
MoveIt's, camodocal's and ETH's from tests/data, ViSP's from $AXXB_VISP_DATASET or
../shared/datasets (skipped when absent; run with ``-s`` to see the reports).
"""
from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import axxb_cv
from axxb_cv import geometry as geo
from axxb_cv._diagnostics import format_axis
from axxb_cv.synthetic import parallel_axis_scene, pure_translation_scene, random_scene
from axxb_cv.selection import _diagnostics as diag_module
from axxb_cv.selection._diagnostics import MotionDiagnosis, diagnose
from axxb_cv.selection._ransac import DualQuaternionRANSAC
from axxb_cv.selection._vector_quantization import VectorQuantizationSelector

from axxb_datasets import load_camodocal, load_eth_streams, load_moveit, load_visp, require


def _motions(G, C, pairs="all"):
    """Eye-in-hand motions A = inv(G_j) G_i, B = C_j inv(C_i) and their (i, j)."""
    n = len(G)
    if pairs == "all":
        i, j = np.triu_indices(n, 1)
    else:
        i = np.arange(n - 1)
        j = i + 1
    return geo.se3_inverse(G[j]) @ G[i], C[j] @ geo.se3_inverse(C[i]), np.stack([i, j], axis=1)


def _scene_motions(scene, pairs="all"):
    return _motions(scene.T_gripper2base, scene.T_target2cam, pairs)


def _rig(R_rel, t_rel, random_state=0):
    """Poses G_i = G_nom [R_rel_i | t_rel_i] and C_i = X^-1 G_i^-1 Y of a random exact rig."""
    rng = np.random.default_rng(random_state)
    X = geo.make_transform(geo.so3_exp(rng.normal(size=3)), rng.uniform(-0.1, 0.1, 3))
    Y = geo.make_transform(geo.so3_exp(rng.normal(size=3)), rng.uniform(-0.5, 0.5, 3))
    G = geo.make_transform(geo.so3_exp(rng.normal(size=3)), rng.uniform(-0.5, 0.5, 3)) \
        @ geo.make_transform(R_rel, t_rel)
    C = geo.se3_inverse(X) @ geo.se3_inverse(G) @ Y      # G_i X C_i = Y
    return G, C


def _about_z(n, random_state=0):
    rng = np.random.default_rng(random_state)
    theta = np.radians(rng.uniform(-60.0, 60.0, n))
    return geo.so3_exp(theta[:, None] * np.array([0.0, 0.0, 1.0])), rng


# ------------------------------------------------------------------ well-posed data
def test_exact_data_has_zero_invariant_gaps_and_nothing_undetermined():
    A, B, P = _scene_motions(random_scene(12, random_state=3))
    d = diagnose(A, B, pairs=P)
    assert isinstance(d, MotionDiagnosis) and d.n_motions == 66
    np.testing.assert_allclose(d.angle_A_deg, np.degrees(geo.rotation_angle(A[:, :3, :3])), atol=1e-12)
    np.testing.assert_allclose(d.translation_B, np.linalg.norm(B[:, :3, 3], axis=1), atol=1e-15)
    # A = X B X^-1 keeps angle and pitch exactly: only rounding (1e-12 deg, 1e-15 m) is left.
    assert d.angle_gap_deg.max() < 1e-10 and d.pitch_gap.max() < 1e-13
    assert d.warnings == [] and d.advice == [] and d.undetermined == []
    assert not d.outlier_mask.any() and d.outlier_poses == []
    assert d.axis_spread_deg > 30 and d.max_axis_angle_deg > 80
    assert 1.0 <= d.axis_condition < 3.0
    assert d.axis_eigenvalues[0] >= d.axis_eigenvalues[1] >= d.axis_eigenvalues[2] > 0
    text = str(d)
    assert "66 motions" in text and "undetermined: nothing" in text and "warnings: none" in text


def test_pairwise_axis_angles_match_brute_force_and_large_m_uses_the_spread(monkeypatch):
    A, B, _ = _scene_motions(random_scene(7, max_angle_deg=60, random_state=11))
    d = diagnose(A, B)
    rv = geo.so3_log(A[:, :3, :3])
    ok = np.linalg.norm(rv, axis=1) >= np.radians(diag_module.AXIS_MIN_ROTATION_DEG)
    n = rv[ok] / np.linalg.norm(rv[ok], axis=1, keepdims=True)
    i, j = np.triu_indices(len(n), 1)
    ang = np.degrees(np.arccos(np.clip(np.abs(np.sum(n[i] * n[j], axis=1)), 0, 1)))
    assert d.min_axis_angle_deg == pytest.approx(ang.min(), abs=1e-6)
    assert d.max_axis_angle_deg == pytest.approx(ang.max(), abs=1e-6)
    # Two equally weighted axes at 60 deg: the spread is half the angle, exactly.
    R = geo.so3_exp(np.radians(40.0) * np.array([[1.0, 0, 0], [0.5, np.sqrt(3) / 2, 0]]))
    two = geo.make_transform(R, np.zeros((2, 3)))
    assert diagnose(two, two).axis_spread_deg == pytest.approx(30.0, abs=1e-9)
    monkeypatch.setattr(diag_module, "PAIRWISE_MAX_MOTIONS", 5)
    big = diagnose(A, B)
    assert big.min_axis_angle_deg is None and big.max_axis_angle_deg is None
    assert big.axis_spread_deg == pytest.approx(d.axis_spread_deg, abs=1e-12)
    assert "not computed" in str(big) and "O(k^2)" in str(big)


# ------------------------------------------------------------------ degenerate geometry
@pytest.mark.parametrize("axis", [(0.0, 0.0, 1.0), (1.0, 1.0, 0.0), (-0.3, 0.5, 0.8)])
def test_parallel_axes_name_the_axis(axis):
    A, B, P = _scene_motions(parallel_axis_scene(10, axis=axis, random_state=1))
    d = diagnose(A, B, pairs=P)
    a = np.asarray(axis) / np.linalg.norm(axis)
    a = a if a[np.argmax(np.abs(a))] > 0 else -a
    np.testing.assert_allclose(d.principal_axis, a, atol=1e-9)
    # Angles near 0 come from arccos/arcsin of rounded unit vectors: about sqrt(eps) rad
    # (1e-6 deg) of rounding, so the bound sits one decade above that.
    assert d.axis_spread_deg < 1e-5 and d.max_axis_angle_deg < 1e-5
    where = f"{format_axis(a)} (gripper frame)"
    assert f"translation along {where}" in d.undetermined
    # parallel_axis_scene translates in a box: the screw axes are distinct lines, which fix the
    # rotation about the axis through the translations, but not through the rotations.
    assert f"rotation about {where} from the rotations alone" in d.undetermined
    assert d.line_spread > 0.1 and not d.planar
    assert f"add motions about an axis at least 30 deg from {where}" in d.advice
    assert any(w.startswith("near-parallel rotation axes") and "undetermined" in w for w in d.warnings)


def test_parallel_axes_with_noise_are_poorly_determined():
    # Camera noise 1 mrad: the camera axes wobble, the gripper's (exact) do not.
    scene = parallel_axis_scene(10, axis=(0, 0, 1), rotation_noise=1e-3, translation_noise=1e-3,
                                random_state=4)
    d = diagnose(*_scene_motions(scene)[:2])
    assert "translation along (0.00, 0.00, 1.00) (gripper frame)" in d.undetermined
    assert not d.outlier_mask.any()
    assert "add motions about an axis at least 30 deg from (0.00, 0.00, 1.00) (gripper frame)" in d.advice


def test_planar_motion():
    # Rotations about z and translations in the xy plane (a SCARA arm, a mobile robot).
    R, rng = _about_z(10)
    G, C = _rig(R, np.column_stack([rng.uniform(-0.3, 0.3, (10, 2)), np.zeros(10)]))
    d = diagnose(*_motions(G, C)[:2])
    assert d.planar and d.line_spread > 0.1
    assert np.abs(d.pitch_A[d.angle_A_deg > 5]).max() < 1e-12
    assert d.undetermined == ["translation along (0.00, 0.00, 1.00) (gripper frame)",
                              "rotation about (0.00, 0.00, 1.00) (gripper frame) from the rotations alone"]
    assert d.warnings[0].startswith("planar motion")


def test_rotations_about_one_line_leave_rotation_and_translation_free():
    # A spindle: every motion turns about the same line, so no translation fixes anything.
    R, _ = _about_z(10)
    G, C = _rig(R, np.zeros((10, 3)))
    d = diagnose(*_motions(G, C)[:2])
    assert d.line_spread < 1e-12
    assert d.undetermined == ["rotation about (0.00, 0.00, 1.00) (gripper frame)",
                              "translation along (0.00, 0.00, 1.00) (gripper frame)"]
    assert "and so is the rotation of X about it" in d.warnings[0]


def test_pure_translations():
    d = diagnose(*_scene_motions(pure_translation_scene(10, random_state=2))[:2])
    # Translations in a box span 3 directions: R_X t_B = t_A fixes R_X, nothing fixes t_X.
    assert d.undetermined == ["translation of X (all three components)"]
    assert d.warnings[0].startswith("no rotation") and "translation of X cannot" in d.warnings[0]
    assert d.axis_spread_deg == 0.0 and d.axis_condition == np.inf


@pytest.mark.parametrize("noise", [0.0, 1e-3], ids=["exact", "1mrad-1mm"])
def test_one_rotation_axis_is_named_and_points_to_the_prior(noise):
    # A SCARA: turns about z, translates in a box; it cannot follow the advice to rotate
    # about another axis, so the diagnosis names its class and the call that calibrates it.
    R, rng = _about_z(12)
    G, C = _rig(R, rng.uniform(-0.3, 0.3, (12, 3)))
    C = C.copy()
    C[:, :3, :3] = geo.so3_exp(noise * rng.normal(size=(12, 3))) @ C[:, :3, :3]
    C[:, :3, 3] += noise * rng.normal(size=(12, 3))
    d = diagnose(*_motions(G, C)[:2])
    assert d.motion_class == "single_axis"
    np.testing.assert_allclose(d.motion_class_axis, [0.0, 0.0, 1.0], atol=1e-3)
    note = [w for w in d.warnings if w.startswith("motion class: one rotation axis")]
    assert len(note) == 1
    assert "(0.00, 0.00, 1.00) (gripper frame)" in note[0] and "SCARA" in note[0]
    assert "translation along the axis is not" in note[0]
    assert "calibrate_hand_eye(..., X_prior=nominal_X)" in note[0]
    assert any("X_prior=nominal_X" in a for a in d.advice)
    assert "motion class: one rotation axis" in str(d)


def test_translations_only_are_named_and_point_to_the_prior():
    d = diagnose(*_scene_motions(pure_translation_scene(10, random_state=2))[:2])
    assert d.motion_class == "translation_only" and d.motion_class_axis is None
    note = [w for w in d.warnings if w.startswith("motion class: translations only")]
    assert len(note) == 1 and "gantry" in note[0]
    assert "X's rotation is determined" in note[0] and "calibrate_hand_eye(..., X_prior=" in note[0]
    assert "motion class: translations only" in str(d)


def test_general_motions_have_the_general_class_and_no_class_warning():
    d = diagnose(*_scene_motions(random_scene(12, rotation_noise=1e-3, translation_noise=1e-3,
                                              random_state=5))[:2])
    assert d.motion_class == "general" and d.motion_class_axis is None
    assert not any(w.startswith("motion class") for w in d.warnings)
    assert "motion class: general" in str(d)


def test_small_rotations():
    d = diagnose(*_scene_motions(random_scene(10, max_angle_deg=3.0, random_state=8))[:2])
    assert d.small_rotation_mask.all() and d.angle_A_deg.max() < 6.5
    assert any(w.startswith("small rotations") for w in d.warnings)
    assert "rotate the gripper by 30 deg or more between poses" in d.advice
    assert d.undetermined == [] and d.max_axis_angle_deg is None


# ------------------------------------------------------------------ inconsistent data
def _corrupt(scene, pose):
    C = scene.T_target2cam.copy()
    # 5.7 deg and 2 cm off: a mis-detected target at one station.
    C[pose] = C[pose] @ geo.make_transform(geo.so3_exp(np.array([0.08, 0.06, 0.0])), [0.02, 0.0, 0.0])
    return scene.T_gripper2base, C


@pytest.mark.parametrize("pairs", ["all", "consecutive"])
def test_outlier_pose_is_named(pairs):
    scene = random_scene(12, rotation_noise=1e-3, translation_noise=1e-3, random_state=3)
    A, B, P = _motions(*_corrupt(scene, 5), pairs)
    d = diagnose(A, B, pairs=P)
    assert d.outlier_poses == [5]
    flagged = P[d.outlier_mask]
    assert np.all((flagged == 5).any(axis=1))           # no false alarm elsewhere
    assert d.outlier_mask.sum() >= (9 if pairs == "all" else 2)
    assert any(w.startswith("suspected outliers") and "poses [5]" in w for w in d.warnings)
    without_pairs = diagnose(A, B)
    assert without_pairs.outlier_poses == [] and np.array_equal(without_pairs.outlier_mask, d.outlier_mask)


def test_translation_error_at_one_pose_is_found_through_its_pitch_gaps():
    # 1 cm off at one station, rotation intact: the angle gaps cannot see it, the pitch gaps of
    # its motions are a few noise levels high, too few beyond the bound for a majority, but
    # their median stands out.
    scene = random_scene(12, rotation_noise=1e-3, translation_noise=1e-3, random_state=3)
    C = scene.T_target2cam.copy()
    C[5, :3, 3] += [0.01, 0.0, 0.0]
    A, B, P = _motions(scene.T_gripper2base, C)
    d = diagnose(A, B, pairs=P)
    assert d.outlier_poses == [5] and d.angle_gap_deg.max() < 0.5
    assert np.all((P[d.outlier_mask] == 5).any(axis=1))


@pytest.mark.parametrize("pairs", ["all", "consecutive"])
@pytest.mark.parametrize("n_poses, seed", [(15, 0), (15, 1), (15, 2), (40, 3), (100, 4)])
def test_noise_alone_raises_no_outlier_alarm(n_poses, seed, pairs):
    # 1 mrad and 1 mm camera noise on motions of decimetres: within the bounds (up to 4,950
    # motions, where the heavier tail of pitch noise shows; see _pitch_mads).
    scene = random_scene(n_poses, rotation_noise=1e-3, translation_noise=1e-3, random_state=seed)
    A, B, P = _scene_motions(scene, pairs)
    d = diagnose(A, B, pairs=P)
    assert not d.outlier_mask.any() and d.outlier_poses == [] and d.warnings == []


def test_unit_mismatch_is_a_unit_warning_not_outliers():
    A, B, _ = _scene_motions(random_scene(12, rotation_noise=1e-3, translation_noise=1e-3, random_state=3))
    B = B.copy()
    B[:, :3, 3] *= 1000.0                                 # camera in millimetres
    d = diagnose(A, B)
    assert len(d.warnings) == 1 and d.warnings[0].startswith("unit mismatch?")
    assert "camera motions translate along their rotation axes 1e+03 times" in d.warnings[0]
    assert not d.outlier_mask.any()


def test_shuffled_pairs_do_not_correspond():
    A, B, _ = _scene_motions(random_scene(12, max_angle_deg=40, random_state=6))
    B = B[np.random.default_rng(0).permutation(len(B))]
    d = diagnose(A, B)
    assert any("do not correspond" in w for w in d.warnings)
    assert np.median(d.angle_gap_deg) > diag_module.MISMATCH_DEG


# ------------------------------------------------------------------ input errors
def test_bad_input_raises_named_errors():
    A, B, P = _scene_motions(random_scene(5, random_state=0))
    with pytest.raises(axxb_cv.InvalidInputError, match=r"A: 10, B: 9"):
        diagnose(A, B[:-1])
    bad = A.copy()
    bad[3, 0, 0] = np.nan
    with pytest.raises(axxb_cv.InvalidInputError, match=r"A\[3\]"):
        diagnose(bad, B)
    with pytest.raises(axxb_cv.InvalidInputError, match="9 rows but A and B hold 10"):
        diagnose(A, B, pairs=P[:-1])
    with pytest.raises(axxb_cv.InvalidInputError, match="explicit"):
        diagnose(A, B, pairs="all")
    with pytest.raises(axxb_cv.InvalidInputError, match="A is empty"):
        diagnose(np.zeros((0, 4, 4)), np.zeros((0, 4, 4)))


# ------------------------------------------------------------------ calibrate_hand_eye warnings
def test_calibrate_hand_eye_names_the_near_parallel_axis():
    # Robot axes within ~1 deg of z (not exactly parallel, which raises): the warning names z.
    R, rng = _about_z(10, random_state=2)
    wobble = geo.so3_exp(rng.normal(scale=np.radians(1.0), size=(10, 3)) * [1.0, 1.0, 0.0])
    G, C = _rig(R @ wobble, rng.uniform(-0.2, 0.2, (10, 3)), random_state=2)
    result = axxb_cv.calibrate_hand_eye(G, C, method="park")
    d = diagnose(*_motions(G, C)[:2])
    assert d.axis_spread_deg < diag_module.PARALLEL_AXES_DEG
    # Both reports name the same axis, within a degree of z.
    assert np.degrees(np.arccos(d.principal_axis[2])) < 1.0
    advice = f"add motions about an axis at least 30 deg from {format_axis(d.principal_axis)}"
    assert any(w.startswith("near-parallel") and advice in w for w in result.diagnostics)
    assert any(advice in w for w in d.warnings)


# ------------------------------------------------------------------ real datasets
def _eth_subsampled(step=15):
    """Every 15th camera pose with the nearest hand sample in time (no time offset applied)."""
    t_hand, T_hand, t_eye, T_eye = load_eth_streams()
    keep = np.arange(0, len(t_eye), step)
    k = np.clip(np.searchsorted(t_hand, t_eye[keep]), 1, len(t_hand) - 1)
    k = np.where(np.abs(t_hand[k - 1] - t_eye[keep]) < np.abs(t_hand[k] - t_eye[keep]), k - 1, k)
    return T_hand[k], geo.se3_inverse(T_eye[keep]), t_hand, t_eye[keep]


def _real(name):
    require(name)
    if name == "visp":
        G, C, _ = load_visp()
    elif name == "moveit":
        G, C, _ = load_moveit()
        G = geo.se3_inverse(G)                 # eye-to-hand: base2gripper, OpenCV's rule
    elif name == "camodocal":
        T1, T2, _ = load_camodocal()
        G, C = T1, geo.se3_inverse(T2)         # FORMAT.txt: gripper2base=T1, target2cam=inv(T2)
    else:
        G, C, _, _ = _eth_subsampled()
    return G, C


@pytest.mark.parametrize("name", ["visp", "moveit", "camodocal", "eth"])
def test_real_datasets(name):
    G, C = _real(name)
    A, B, P = _motions(G, C)
    d = diagnose(A, B, pairs=P)
    print(f"\n=== {name}: {len(G)} poses\n{d}")
    assert d.undetermined == []
    assert d.axis_spread_deg > 10                       # well spread axes on every dataset
    if name in ("visp", "moveit"):
        # Clean data (EXPECTED.txt): sub-degree angle gaps, nothing to warn about.
        assert d.warnings == [] and d.angle_gap_deg.max() < 1.0
    elif name == "camodocal":
        # EXPECTED.txt: frame 36 is a gross outlier.  Frame 21 is the next worst: its motions'
        # median angle gap is over 4 times the session's (5.2 vs 1.2 deg).
        assert d.outlier_poses == [21, 36]
        k21 = (P == 21).any(axis=1)
        assert np.median(d.angle_gap_deg[k21]) > 4 * np.median(d.angle_gap_deg)
    else:
        # The first camera frame is stamped 0.5 s before the first hand sample, so the nearest
        # hand pose is not where the hand was: diagnose finds it without knowing X.
        _, _, t_hand, t_eye = _eth_subsampled()
        assert t_eye[0] < t_hand[0] - 0.4
        assert d.outlier_poses == [0]


# ------------------------------------------------------------------ calibrate_hand_eye(select=...)
def test_import_axxb_cv_does_not_import_selection():
    code = "import sys, axxb_cv; sys.exit('selection' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code], check=False).returncode == 0


def test_select_none_is_todays_behaviour_and_bad_select_raises():
    scene = random_scene(8, rotation_noise=1e-3, translation_noise=1e-3, random_state=1)
    plain = axxb_cv.calibrate_hand_eye(scene.T_gripper2base, scene.T_target2cam, method="park")
    same = axxb_cv.calibrate_hand_eye(scene.T_gripper2base, scene.T_target2cam, method="park", select=None)
    np.testing.assert_array_equal(plain.X, same.X)
    assert "selection" not in same.extras
    with pytest.raises(axxb_cv.InvalidInputError, match="select='magic'"):
        axxb_cv.calibrate_hand_eye(scene.T_gripper2base, scene.T_target2cam, select="magic")
    with pytest.raises(axxb_cv.InvalidInputError, match="select=3"):
        axxb_cv.calibrate_hand_eye(scene.T_gripper2base, scene.T_target2cam, select=3)


class _InvariantFilter:
    """A minimal RANSAC-like selector: inliers are the motions diagnose does not flag.

    The contract is scikit-learn's SelectorMixin's (``get_support``); ``inlier_mask_`` marks the
    choice as an inlier verdict, so that outlier poses are dropped.
    """

    def fit(self, A, B):
        self.inlier_mask_ = ~diagnose(A, B).outlier_mask
        return self

    def get_support(self):
        return self.inlier_mask_


class _Every3rd:
    """A minimal VQ-like selector: every third candidate."""

    def fit(self, A, B):
        self.support_ = np.arange(len(A)) % 3 == 0
        return self

    def get_support(self):
        return self.support_


@pytest.mark.parametrize("method", ["park", "maximum_likelihood"])
def test_select_accepts_any_fitted_selector(method):
    # The wiring alone, independent of selection.ransac: an outlier pose is dropped with all its
    # motions, the result covers the kept pairs, maximum likelihood the kept poses only.
    scene = random_scene(12, rotation_noise=1e-3, translation_noise=1e-3, random_state=3)
    G, C = _corrupt(scene, 5)
    result = axxb_cv.calibrate_hand_eye(G, C, method=method, select=_InvariantFilter())
    sel = result.extras["selection"]
    assert sel["method"] == "_InvariantFilter" and sel["outlier_poses"] == [5] and sel["n_candidates"] == 66
    assert result.n_motions == 55 and not np.any(result.pairs == 5)
    assert result.rotation_residuals_deg.shape == (55,)
    assert result.diagnostics[-1] == ("selection (_InvariantFilter): calibrated on 55 of 66 motions, "
                                      "the selector's inliers; dropped poses [5], most of "
                                      "whose motions are outliers")
    keep = np.delete(np.arange(12), 5)
    np.testing.assert_array_equal(sel["used_poses"], keep)
    if method == "maximum_likelihood":
        direct = axxb_cv.calibrate_hand_eye(G[keep], C[keep], method=method)
        np.testing.assert_allclose(result.X, direct.X, atol=1e-9)
        np.testing.assert_allclose(result.covariance, direct.covariance, rtol=1e-6, atol=1e-15)
    else:
        direct = axxb_cv.calibrate_hand_eye(G, C, method=method, pairs=result.pairs)
        np.testing.assert_allclose(result.X, direct.X, atol=1e-12)
    # 1 mrad camera noise on 11 clean poses: about 0.1 deg.
    assert geo.rotation_distance_deg(result.R, scene.R_true) < 0.3
    every = axxb_cv.calibrate_hand_eye(G, C, method="park", pairs="consecutive", select=_Every3rd())
    np.testing.assert_array_equal(every.pairs, np.stack([np.arange(0, 11, 3), np.arange(1, 12, 3)], 1))
    assert every.diagnostics[-1].startswith("selection (_Every3rd): calibrated on 4 of 11 motions")


def test_select_eye_to_hand_and_too_few_kept():
    scene = random_scene(10, setup="eye_to_hand", rotation_noise=1e-3, translation_noise=1e-3,
                         random_state=4)
    result = axxb_cv.calibrate_hand_eye(scene.T_gripper2base, scene.T_target2cam, method="park",
                                        setup="eye_to_hand", select=_InvariantFilter())
    assert result.n_motions == 45 and result.extras["selection"]["outlier_poses"] == []
    assert geo.rotation_distance_deg(result.R, scene.R_true) < 0.3

    class _One:
        def fit(self, A, B):
            self.support_ = np.arange(len(A)) == 0
            return self

        def get_support(self):
            return self.support_

    with pytest.raises(axxb_cv.DegenerateMotionError, match="kept 1 of 45 motions"):
        axxb_cv.calibrate_hand_eye(scene.T_gripper2base, scene.T_target2cam, setup="eye_to_hand",
                                   select=_One())


@pytest.mark.parametrize("method", ["park", "maximum_likelihood"])
def test_select_ransac_drops_the_outlier_pose(method):
    scene = random_scene(12, rotation_noise=1e-3, translation_noise=1e-3, random_state=3)
    G, C = _corrupt(scene, 5)
    plain = axxb_cv.calibrate_hand_eye(G, C, method=method)
    result = axxb_cv.calibrate_hand_eye(G, C, method=method, select=DualQuaternionRANSAC(random_state=0))
    sel = result.extras["selection"]
    assert sel["method"] == "ransac" and sel["outlier_poses"] == [5] and sel["n_candidates"] == 66
    assert not np.any(result.pairs == 5) and result.n_motions == len(sel["inlier_pairs"]) == 55
    np.testing.assert_array_equal(result.pairs, sel["inlier_pairs"])
    assert result.diagnostics[-1].startswith("selection (ransac)") and "[5]" in result.diagnostics[-1]
    err = geo.rotation_distance_deg(result.R, scene.R_true)
    err_plain = geo.rotation_distance_deg(plain.R, scene.R_true)
    # 1 mrad camera noise on 11 clean poses: about 0.1 deg; the bad pose costs the plain fit more.
    assert err < 0.3 and err < err_plain
    if method == "maximum_likelihood":
        # Absolute poses: exactly the fit on the 11 kept poses.
        keep = np.delete(np.arange(12), 5)
        np.testing.assert_array_equal(sel["used_poses"], keep)
        direct = axxb_cv.calibrate_hand_eye(G[keep], C[keep], method=method)
        np.testing.assert_allclose(result.X, direct.X, atol=1e-9)
        assert np.all(np.isfinite(result.covariance))


def test_select_ransac_on_camodocal_finds_frame_36():
    require("camodocal")
    T1, T2, X_ref = load_camodocal()
    result = axxb_cv.calibrate_hand_eye(T1, geo.se3_inverse(T2), method="park",
                                        select=DualQuaternionRANSAC(random_state=0))
    assert 36 in result.extras["selection"]["outlier_poses"]
    assert not np.any(result.pairs == 36)
    # EXPECTED.txt's loose band for this noisy session (the reference is not ground truth).
    assert geo.rotation_distance_deg(result.R, X_ref[:3, :3]) < 10
    assert np.linalg.norm(result.t - X_ref[:3, 3]) < 0.03


@pytest.mark.parametrize("method", ["park", "maximum_likelihood"])
def test_select_vq_calibrates_on_the_selected_pairs(method):
    scene = random_scene(25, rotation_noise=1e-3, translation_noise=1e-3, max_angle_deg=45,
                         random_state=7)
    G, C = scene.T_gripper2base, scene.T_target2cam
    selector = VectorQuantizationSelector(12, random_state=0)
    result = axxb_cv.calibrate_hand_eye(G, C, method=method, select=selector)
    sel = result.extras["selection"]
    candidates = np.stack(np.triu_indices(25, 1), axis=1)
    np.testing.assert_array_equal(result.pairs, candidates[np.sort(selector.selected_)])
    assert sel["method"] == "vq" and result.n_motions == len(selector.selected_) <= 12
    assert result.diagnostics[-1].startswith("selection (vq)")
    # 12 well-spread motions of 1 mrad noise: within a few tenths of a degree.
    assert geo.rotation_distance_deg(result.R, scene.R_true) < 0.5
    np.testing.assert_array_equal(sel["used_poses"], np.unique(result.pairs))


def test_select_strings_run_with_the_default_estimators():
    scene = random_scene(20, rotation_noise=1e-3, translation_noise=1e-3, max_angle_deg=45,
                         random_state=2)
    G, C = scene.T_gripper2base, scene.T_target2cam
    for select in ("ransac", "vq", "info"):
        result = axxb_cv.calibrate_hand_eye(G, C, method="park", select=select)
        assert result.extras["selection"]["method"] == select
        assert geo.rotation_distance_deg(result.R, scene.R_true) < 0.5
