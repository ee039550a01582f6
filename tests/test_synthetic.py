"""Tests of the seeded scene generators in axxb_cv.synthetic.

Conventions (the README's): eye-in-hand A_ij = inv(G_j) G_i, B_ij = C_j inv(C_i) with
G = gripper2base, C = target2cam and X = cam2gripper; for eye-to-hand the same formulas
on G' = base2gripper (what cv2 is given) give X = cam2base.
"""
from __future__ import annotations

import cv2
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from axxb_cv.synthetic import (
    Scene,
    opencv_scene,
    parallel_axis_scene,
    pure_translation_scene,
    random_scene,
)

SETUPS = ["eye_in_hand", "eye_to_hand"]


# ----------------------------------------------------------------------------- helpers

def _inv(T):
    Rt = np.swapaxes(T[..., :3, :3], -1, -2)
    out = np.zeros_like(T)
    out[..., :3, :3] = Rt
    out[..., :3, 3] = -np.einsum("...ij,...j->...i", Rt, T[..., :3, 3])
    out[..., 3, 3] = 1.0
    return out


def _T(R, t):
    T = np.zeros(R.shape[:-2] + (4, 4))
    T[..., :3, :3] = R
    T[..., :3, 3] = t
    T[..., 3, 3] = 1.0
    return T


def _all_pair_motions(scene: Scene):
    """A_ij, B_ij for all i < j from the cv2-form fields (so both setups use one formula)."""
    H = _T(scene.R_gripper2base, scene.t_gripper2base)
    C = _T(scene.R_target2cam, scene.t_target2cam)
    i, j = np.triu_indices(scene.n_poses, k=1)
    A = _inv(H[j]) @ H[i]
    B = C[j] @ _inv(C[i])
    return A, B


def _closure_error(scene: Scene):
    A, B = _all_pair_motions(scene)
    X = scene.X_true
    return np.max(np.abs(A @ X - X @ B))


def _rot_angle_deg(Ra, Rb):
    return np.rad2deg(np.linalg.norm(Rotation.from_matrix(np.swapaxes(Ra, -1, -2) @ Rb).as_rotvec(), axis=-1))


def _assert_proper_rotations(R, tol=1e-12):
    R = np.asarray(R)
    eye = np.broadcast_to(np.eye(3), R.shape)
    assert np.max(np.abs(np.swapaxes(R, -1, -2) @ R - eye)) < tol
    assert np.all(np.abs(np.linalg.det(R) - 1.0) < tol)


def _scenes_for(setup, noise=False, seed=0):
    """One scene of each generator for a setup."""
    if noise:
        return [opencv_scene(10, setup=setup, noise=True, random_state=seed),
                random_scene(12, setup=setup, rotation_noise=0.003, translation_noise=0.002,
                             random_state=seed)]
    return [
        opencv_scene(10, setup=setup, random_state=seed),
        random_scene(12, setup=setup, random_state=seed),
        random_scene(12, setup=setup, scale=1000.0, max_angle_deg=60.0, random_state=seed),
        parallel_axis_scene(8, setup=setup, random_state=seed),
        pure_translation_scene(8, setup=setup, random_state=seed),
    ]


# ----------------------------------------------------------------------------- structure

@pytest.mark.parametrize("setup", SETUPS)
def test_shapes_dtypes_and_consistency_of_fields(setup):
    for scene in _scenes_for(setup) + _scenes_for(setup, noise=True):
        n = scene.n_poses
        assert scene.setup == setup
        assert scene.R_gripper2base.shape == (n, 3, 3) and scene.t_gripper2base.shape == (n, 3)
        assert scene.R_target2cam.shape == (n, 3, 3) and scene.t_target2cam.shape == (n, 3)
        assert scene.T_gripper2base.shape == (n, 4, 4) and scene.T_target2cam.shape == (n, 4, 4)
        assert scene.R_true.shape == (3, 3) and scene.t_true.shape == (3,)
        assert scene.X_true.shape == (4, 4) and scene.Y_true.shape == (4, 4)
        for arr in (scene.R_gripper2base, scene.t_gripper2base, scene.R_target2cam,
                    scene.t_target2cam, scene.T_gripper2base, scene.T_target2cam, scene.X_true):
            assert arr.dtype == np.float64 and np.all(np.isfinite(arr))
        _assert_proper_rotations(scene.R_gripper2base)
        _assert_proper_rotations(scene.R_target2cam)
        _assert_proper_rotations(scene.T_gripper2base[:, :3, :3])
        _assert_proper_rotations(scene.R_true)
        np.testing.assert_array_equal(scene.X_true[:3, :3], scene.R_true)
        np.testing.assert_array_equal(scene.X_true[:3, 3], scene.t_true)
        np.testing.assert_array_equal(scene.T_target2cam[:, :3, :3], scene.R_target2cam)
        np.testing.assert_array_equal(scene.T_target2cam[:, :3, 3], scene.t_target2cam)
        np.testing.assert_array_equal(scene.T_gripper2base[:, 3], np.tile([0, 0, 0, 1.0], (n, 1)))
        H = _T(scene.R_gripper2base, scene.t_gripper2base)
        scale = max(1.0, np.max(np.abs(scene.t_gripper2base)))
        if setup == "eye_in_hand":
            # cv2 is given gripper2base itself
            np.testing.assert_allclose(H, scene.T_gripper2base, atol=1e-13 * scale)
        else:
            # cv2 is given base2gripper; T_gripper2base is the real gripper2base
            np.testing.assert_allclose(_inv(H), scene.T_gripper2base, atol=1e-12 * scale)
            assert not np.allclose(H, scene.T_gripper2base)


def test_cv2_args_are_the_cv2_fields():
    scene = opencv_scene(random_state=3, setup="eye_to_hand")
    args = scene.cv2_args()
    assert args[0] is scene.R_gripper2base and args[1] is scene.t_gripper2base
    assert args[2] is scene.R_target2cam and args[3] is scene.t_target2cam


# ----------------------------------------------------------------------------- exactness

@pytest.mark.parametrize("setup", SETUPS)
@pytest.mark.parametrize("seed", range(5))
def test_noise_free_scenes_satisfy_AX_equals_XB(setup, seed):
    for scene in _scenes_for(setup, seed=seed):
        # Lengths are relative: compare in the scene's unit (scale=1000 scenes are in mm).
        unit = max(1.0, np.max(np.abs(scene.T_target2cam[:, :3, 3])))
        assert _closure_error(scene) / unit < 1e-10


@pytest.mark.parametrize("setup", SETUPS)
def test_noise_free_loop_closure_with_the_real_gripper2base(setup):
    """The documented loop equations hold on the T_* fields for both setups."""
    for scene in _scenes_for(setup):
        G, C, X, Y = scene.T_gripper2base, scene.T_target2cam, scene.X_true, scene.Y_true
        unit = max(1.0, np.max(np.abs(C[:, :3, 3])))
        if setup == "eye_in_hand":
            err = np.max(np.abs(G @ X @ C - Y))          # gripper2base cam2gripper target2cam = target2base
        else:
            err = np.max(np.abs(G @ Y - X @ C))          # gripper2base target2gripper = cam2base target2cam
        assert err / unit < 1e-10


@pytest.mark.parametrize("setup", SETUPS)
def test_noisy_scenes_do_not_close_exactly(setup):
    for scene in _scenes_for(setup, noise=True):
        assert _closure_error(scene) > 1e-4


@pytest.mark.parametrize("eye_to_hand", [False, True])
@pytest.mark.parametrize("seed", range(20))
def test_cv2_park_recovers_X_on_noise_free_opencv_scene(eye_to_hand, seed):
    scene = opencv_scene(10, eye_to_hand=eye_to_hand, random_state=seed)
    R, t = cv2.calibrateHandEye(*scene.cv2_args(), method=cv2.CALIB_HAND_EYE_PARK)
    # OpenCV's own criterion: rvec and tvec differences below 1e-8.
    rvec_diff = np.linalg.norm(cv2.Rodrigues(R)[0].ravel() - cv2.Rodrigues(scene.R_true)[0].ravel())
    assert rvec_diff < 1e-8
    assert np.linalg.norm(t.ravel() - scene.t_true) < 1e-8


@pytest.mark.parametrize("setup", SETUPS)
def test_cv2_recovers_X_on_noise_free_random_scene(setup):
    for seed in range(5):
        scene = random_scene(10, setup=setup, random_state=seed)
        R, t = cv2.calibrateHandEye(*scene.cv2_args(), method=cv2.CALIB_HAND_EYE_PARK)
        assert _rot_angle_deg(R, scene.R_true) < 1e-8
        assert np.linalg.norm(t.ravel() - scene.t_true) < 1e-8


# ----------------------------------------------------------------------------- OpenCV's distributions
# Statistical checks over many seeded scenes (marked slow).  Their bounds were set on seeds
# 0-199, 0-299 and 0-49; they run on as many held-out seeds from HELD_OUT_SEED on.
HELD_OUT_SEED = 1000


def _angle_rad(R):
    return np.linalg.norm(Rotation.from_matrix(R).as_rotvec(), axis=-1)


@pytest.mark.slow
def test_opencv_scene_distributions_match_the_cpp_test():
    """Ranges of generatePose: |theta * a| <= sqrt(3) theta_max, |t_k| in the given ranges."""
    # Measured on seeds 1000-1199: positive signs 0.498, mean angle 0.45 deg from its
    # expectation (seeds 0-199: 0.494 and 0.16 deg).
    seeds = range(HELD_OUT_SEED, HELD_OUT_SEED + 200)
    scenes = [opencv_scene(10, random_state=s) for s in seeds]
    G = np.stack([sc.T_gripper2base for sc in scenes])
    X = np.stack([sc.X_true for sc in scenes])
    Y = np.stack([sc.Y_true for sc in scenes])
    tg = np.abs(G[..., :3, 3])
    assert tg.min() >= 0.5 and tg.max() < 1.5
    assert np.abs(X[:, :3, 3]).min() >= 0.05 and np.abs(X[:, :3, 3]).max() < 0.5
    assert np.abs(Y[:, :3, 3]).min() >= 0.5 and np.abs(Y[:, :3, 3]).max() < 3.5
    # Signs of translation components are +-1 with probability 1/2.
    assert abs(np.mean(G[..., :3, 3] > 0) - 0.5) < 0.03
    # The axis is not normalised: the angle is theta * |a| with |a| <= sqrt(3).
    ang_g = _angle_rad(G[..., :3, :3].reshape(-1, 3, 3))
    assert ang_g.max() <= np.sqrt(3) * np.deg2rad(45) + 1e-12
    # E|a| for a uniform in [-1, 1]^3 is about 0.9606; E theta = 25 deg.
    assert abs(np.mean(ang_g) - np.deg2rad(25) * 0.9606) < np.deg2rad(1.0)
    ang_x = _angle_rad(X[:, :3, :3])
    assert ang_x.max() <= np.sqrt(3) * np.deg2rad(50) + 1e-12

    eth = [opencv_scene(10, setup="eye_to_hand", random_state=s) for s in seeds]
    Xe = np.stack([sc.X_true for sc in eth])
    Ye = np.stack([sc.Y_true for sc in eth])
    assert np.abs(Xe[:, :3, 3]).min() >= 0.5 and np.abs(Xe[:, :3, 3]).max() < 3.5
    assert np.abs(Ye[:, :3, 3]).min() >= 0.05 and np.abs(Ye[:, :3, 3]).max() < 0.5


@pytest.mark.slow
def test_opencv_scene_noise_levels():
    """Noise on target2cam: 0.002 rad on the rvec, 0.005 on t; eye-to-hand robot: 0.001 / 0.001."""
    # Measured on seeds 1000-1299: standard deviations within 1.3 % of the nominal (seeds
    # 0-299: 0.9 %).
    rv, tv, rr, tr, rr_eih = [], [], [], [], []
    for seed in range(HELD_OUT_SEED, HELD_OUT_SEED + 300):
        for eth in (False, True):
            clean = opencv_scene(10, eye_to_hand=eth, noise=False, random_state=seed)
            noisy = opencv_scene(10, eye_to_hand=eth, noise=True, random_state=seed)
            # Same seed, same geometry: noise is drawn after everything else.
            np.testing.assert_array_equal(clean.X_true, noisy.X_true)
            rv.append(Rotation.from_matrix(noisy.R_target2cam).as_rotvec()
                      - Rotation.from_matrix(clean.R_target2cam).as_rotvec())
            tv.append(noisy.t_target2cam - clean.t_target2cam)
            drv = (Rotation.from_matrix(noisy.R_gripper2base).as_rotvec()
                   - Rotation.from_matrix(clean.R_gripper2base).as_rotvec())
            if eth:
                rr.append(drv)
                tr.append(noisy.t_gripper2base - clean.t_gripper2base)
            else:
                rr_eih.append(drv)
    rv, tv, rr, tr = (np.concatenate(v) for v in (rv, tv, rr, tr))
    assert abs(rv.std() / 0.002 - 1) < 0.05 and abs(rv.mean()) < 1e-4
    assert abs(tv.std() / 0.005 - 1) < 0.05 and abs(tv.mean()) < 2e-4
    assert abs(rr.std() / 0.001 - 1) < 0.05
    assert abs(tr.std() / 0.001 - 1) < 0.05
    # OpenCV's eye-in-hand generator perturbs a discarded copy of the robot pose.
    assert np.max(np.abs(np.concatenate(rr_eih))) == 0.0


@pytest.mark.slow
def test_opencv_scene_noisy_accuracy_is_within_opencv_thresholds():
    """cv2 PARK meets the OpenCV test's noise thresholds (rvec 2e-2, tvec 5e-2) on our scenes."""
    # Measured on seeds 1000-1049: worst rvec 0.0081, |t| 0.038 (seeds 0-49: 0.0073, 0.042).
    for eth in (False, True):
        for seed in range(HELD_OUT_SEED, HELD_OUT_SEED + 50):
            scene = opencv_scene(10, eye_to_hand=eth, noise=True, random_state=seed)
            R, t = cv2.calibrateHandEye(*scene.cv2_args(), method=cv2.CALIB_HAND_EYE_PARK)
            rvec_diff = np.linalg.norm(cv2.Rodrigues(R)[0].ravel() - cv2.Rodrigues(scene.R_true)[0].ravel())
            assert rvec_diff < 2e-2
            assert np.linalg.norm(t.ravel() - scene.t_true) < 5e-2


# ----------------------------------------------------------------------------- scale and seeds

@pytest.mark.parametrize("setup", SETUPS)
@pytest.mark.parametrize("make", [random_scene, parallel_axis_scene, pure_translation_scene])
def test_scale_multiplies_every_length_exactly(setup, make):
    m = make(9, setup=setup, random_state=11)
    mm = make(9, setup=setup, scale=1000.0, random_state=11)
    for name in ("R_gripper2base", "R_target2cam", "R_true"):
        np.testing.assert_array_equal(getattr(mm, name), getattr(m, name))
    for name in ("t_gripper2base", "t_target2cam", "t_true"):
        np.testing.assert_array_equal(getattr(mm, name), 1000.0 * getattr(m, name))
    for name in ("T_gripper2base", "T_target2cam", "X_true", "Y_true"):
        a, b = getattr(mm, name), getattr(m, name)
        np.testing.assert_array_equal(a[..., :3, :3], b[..., :3, :3])
        np.testing.assert_array_equal(a[..., :3, 3], 1000.0 * b[..., :3, 3])


def test_scale_with_noise_keeps_the_same_draws():
    """Noise in the scene's unit: scale=1000 with 0.5 mm equals 1000 x (scale=1 with 0.0005 m)."""
    m = random_scene(15, rotation_noise=1e-3, translation_noise=5e-4, random_state=5)
    mm = random_scene(15, rotation_noise=1e-3, translation_noise=0.5, scale=1000.0, random_state=5)
    np.testing.assert_array_equal(mm.R_target2cam, m.R_target2cam)
    np.testing.assert_allclose(mm.t_target2cam, 1000.0 * m.t_target2cam, rtol=1e-13, atol=1e-12)


@pytest.mark.parametrize("make", [opencv_scene, random_scene, parallel_axis_scene, pure_translation_scene])
def test_seeds_reproduce(make):
    kwargs = {} if make is opencv_scene else {"rotation_noise": 1e-3, "translation_noise": 1e-3}
    if make is opencv_scene:
        kwargs["noise"] = True
    a = make(8, random_state=42, **kwargs)
    b = make(8, random_state=42, **kwargs)
    c = make(8, random_state=43, **kwargs)
    g1 = make(8, random_state=np.random.default_rng(42), **kwargs)
    for name in ("R_gripper2base", "t_gripper2base", "R_target2cam", "t_target2cam", "X_true",
                 "T_gripper2base", "T_target2cam", "Y_true"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
        np.testing.assert_array_equal(getattr(a, name), getattr(g1, name))
    assert not np.allclose(a.t_target2cam, c.t_target2cam)


def test_generator_is_consumed_and_global_state_untouched():
    rng = np.random.default_rng(0)
    s1 = random_scene(6, random_state=rng)
    s2 = random_scene(6, random_state=rng)   # same generator, advanced: a different scene
    assert not np.allclose(s1.X_true, s2.X_true)
    np.random.seed(123)
    before = np.random.random()
    np.random.seed(123)
    random_scene(6)
    opencv_scene(noise=True)
    assert np.random.random() == before


def test_noise_levels_only_change_the_noise():
    a = random_scene(10, random_state=9)
    b = random_scene(10, rotation_noise=0.01, translation_noise=0.01, random_state=9)
    c = random_scene(10, rotation_noise=0.02, translation_noise=0.02, random_state=9)
    np.testing.assert_array_equal(a.X_true, b.X_true)
    np.testing.assert_array_equal(a.T_gripper2base, b.T_gripper2base)
    # Same standard-normal draws: doubling sigma doubles the translation noise.
    np.testing.assert_allclose(c.t_target2cam - a.t_target2cam, 2 * (b.t_target2cam - a.t_target2cam),
                               atol=1e-14)


# ----------------------------------------------------------------------------- random_scene geometry

@pytest.mark.parametrize("setup", SETUPS)
def test_random_scene_is_realistic(setup):
    scene = random_scene(40, setup=setup, max_angle_deg=30.0, random_state=1)
    t = scene.t_target2cam
    lo, hi = (0.35, 0.75) if setup == "eye_in_hand" else (0.8, 1.4)
    assert np.all((t[:, 2] >= lo) & (t[:, 2] <= hi))            # target in front of the camera
    assert np.all(np.abs(t[:, :2]) <= 0.1 * t[:, 2:3] + 1e-12)   # near the optical axis
    # The target faces the camera: its normal (z) points back at the camera, tilted <= 30 deg.
    normal_in_cam = scene.R_target2cam[:, :, 2]
    tilt = np.rad2deg(np.arccos(np.clip(-normal_in_cam[:, 2], -1, 1)))
    assert tilt.max() <= 30.0 + 1e-9
    # Relative robot rotation axes are well spread: no dominant direction.
    A, _ = _all_pair_motions(scene)
    axes = Rotation.from_matrix(A[:, :3, :3]).as_rotvec()
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    eig = np.linalg.eigvalsh(axes.T @ axes / len(axes))
    assert eig.min() > 0.15


def test_scene_noise_magnitude():
    """rotation_noise is the per-component std of the rotation-vector noise, in radians."""
    a = random_scene(2000, random_state=2)
    b = random_scene(2000, rotation_noise=0.004, translation_noise=0.003, random_state=2)
    w = Rotation.from_matrix(b.R_target2cam @ np.swapaxes(a.R_target2cam, 1, 2)).as_rotvec()
    assert abs(w.std() / 0.004 - 1) < 0.05
    assert abs((b.t_target2cam - a.t_target2cam).std() / 0.003 - 1) < 0.05
    np.testing.assert_array_equal(b.R_gripper2base, a.R_gripper2base)   # robot poses are exact


# ----------------------------------------------------------------------------- degenerate scenes

@pytest.mark.parametrize("setup", SETUPS)
def test_parallel_axis_scene_has_one_rotation_axis(setup):
    axis = np.array([0.3, -0.2, 0.9])
    scene = parallel_axis_scene(10, setup=setup, axis=axis, random_state=4)
    A, B = _all_pair_motions(scene)
    rv = Rotation.from_matrix(A[:, :3, :3]).as_rotvec()
    keep = np.linalg.norm(rv, axis=1) > 1e-6
    u = rv[keep] / np.linalg.norm(rv[keep], axis=1, keepdims=True)
    # All axes parallel (up to sign): rank one.
    sv = np.linalg.svd(u, compute_uv=False)
    assert sv[1] < 1e-8 * sv[0]
    if setup == "eye_in_hand":
        a = axis / np.linalg.norm(axis)
        assert np.allclose(np.abs(u @ a), 1.0, atol=1e-10)
    # The camera side is degenerate too (B is a conjugate of A).
    rvb = Rotation.from_matrix(B[:, :3, :3]).as_rotvec()
    ub = rvb[keep] / np.linalg.norm(rvb[keep], axis=1, keepdims=True)
    assert np.linalg.svd(ub, compute_uv=False)[1] < 1e-8
    assert _closure_error(scene) < 1e-10


@pytest.mark.parametrize("setup", SETUPS)
def test_pure_translation_scene_has_no_rotation(setup):
    scene = pure_translation_scene(10, setup=setup, random_state=4)
    A, B = _all_pair_motions(scene)
    assert np.max(np.abs(A[:, :3, :3] - np.eye(3))) < 1e-12
    assert np.max(np.abs(B[:, :3, :3] - np.eye(3))) < 1e-12
    assert np.max(np.linalg.norm(A[:, :3, 3], axis=1)) > 0.05   # it does move
    # Translations are well spread (rank 3), so only X's translation is undetermined.
    assert np.linalg.matrix_rank(A[:, :3, 3], tol=1e-6) == 3
    assert _closure_error(scene) < 1e-10


# ----------------------------------------------------------------------------- argument checks

@pytest.mark.parametrize("kwargs", [
    {"setup": "eye_on_hand"},
    {"rotation_noise": -1.0},
    {"translation_noise": np.nan},
    {"scale": 0.0},
    {"max_angle_deg": 0.0},
])
def test_bad_arguments_raise_value_error(kwargs):
    with pytest.raises(ValueError):
        random_scene(5, **kwargs)


def test_bad_n_poses_and_axis_raise():
    with pytest.raises(ValueError):
        random_scene(1)
    with pytest.raises(ValueError):
        opencv_scene(2.5)
    with pytest.raises(ValueError):
        parallel_axis_scene(5, axis=[0.0, 0.0, 0.0])
