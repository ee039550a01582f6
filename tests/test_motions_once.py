"""One call turns the poses into motions once.

``calibrate_hand_eye`` builds one ``PoseMotions`` from the poses; the selection, the solve,
the unit conversion, the turned-frame Tsai and the diagnostics derive theirs from it
(``with_pairs``, ``of_poses``, ``with_camera_scaled``, ``with_camera_turned``), which reuse its
rotations and quaternions.  A derived set must equal the set built afresh from the same poses.
"""
import numpy as np
import pytest

import axxb_cv
from axxb_cv import geometry as geo
from axxb_cv._motions import PoseMotions
from axxb_cv.solvers import solve
from axxb_cv.synthetic import random_scene


def _scene(seed, n=12):
    return random_scene(n, rotation_noise=1e-3, translation_noise=1e-3, random_state=seed)


def _same(a: PoseMotions, b: PoseMotions):
    assert a.n_poses == b.n_poses and a.n_motions == b.n_motions
    np.testing.assert_allclose(a.length_scale, b.length_scale, rtol=1e-13)
    for name in ("RG", "RC", "tG", "u", "tC"):
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=1e-12, atol=1e-13)
    # quaternions up to their per-pose sign
    for qa, qb in ((a.qG, b.qG), (a.qC, b.qC)):
        np.testing.assert_allclose(np.abs(np.sum(qa * qb, axis=1)), 1.0, atol=1e-12)
    np.testing.assert_allclose(a.T_gripper2base, b.T_gripper2base, atol=1e-12)
    np.testing.assert_allclose(a.T_target2cam, b.T_target2cam, atol=1e-12)
    for method in ("park", "tsai", "daniilidis"):
        np.testing.assert_allclose(solve(a, method), solve(b, method), atol=1e-10)


@pytest.mark.parametrize("seed", [3, 4])
def test_derived_motion_sets_equal_fresh_ones(seed):
    s = _scene(seed)
    G, C = s.T_gripper2base, s.T_target2cam
    full = PoseMotions(G, C)
    rows = np.array([[0, 3], [5, 1], [2, 9], [7, 11], [4, 8], [10, 6]])
    _same(full.with_pairs(rows), PoseMotions(G, C, rows))
    used = np.array([1, 2, 5, 7, 8, 11])
    sub = np.array([[0, 2], [1, 3], [4, 5], [0, 5]])
    _same(full.of_poses(used, sub), PoseMotions(G[used], C[used], sub))
    scaled = C.copy()
    scaled[:, :3, 3] /= 1000.0
    _same(full.with_camera_scaled(1000.0), PoseMotions(G, scaled))
    R_turn = geo.so3_exp(np.array([[0.3, -1.2, 2.0]]))[0]
    turned = np.einsum("ab,nbc->nac", geo.make_transform(R_turn[None], np.zeros((1, 3)))[0], C)
    _same(full.with_camera_turned(R_turn), PoseMotions(G, turned))


def _count_constructions(monkeypatch):
    calls = []
    original = PoseMotions.__init__

    def counting(self, *args, **kwargs):
        calls.append(1)
        original(self, *args, **kwargs)

    monkeypatch.setattr(PoseMotions, "__init__", counting)
    return calls


@pytest.mark.parametrize("kwargs", [
    {"method": "park"},
    {"method": "tsai"},
    {"method": "maximum_likelihood"},
    {"method": "park", "pairs": "consecutive"},
    {"method": "andreff", "estimate_scale": True},
    {"method": "park", "select": "vq", "random_state": 0},
    {"method": "maximum_likelihood", "select": "vq", "random_state": 0},
    {"method": "tsai", "setup": "eye_to_hand"},
], ids=lambda k: ",".join(f"{a}={b}" for a, b in k.items()))
def test_calibrate_hand_eye_forms_the_motions_once(monkeypatch, kwargs):
    s = _scene(5, n=15)
    G, C = s.T_gripper2base, s.T_target2cam
    if kwargs.get("setup") == "eye_to_hand":
        G = geo.se3_inverse(G)
    if kwargs.get("estimate_scale"):
        C = C.copy()
        C[:, :3, 3] *= 7.0
    calls = _count_constructions(monkeypatch)
    result = axxb_cv.calibrate_hand_eye(G, C, **kwargs)
    assert result.diagnostics == [] or all(line.startswith("selection (") for line in result.diagnostics)
    assert len(calls) == 1


def test_turned_frame_tsai_derives_its_motions(monkeypatch):
    """Tsai near its half-turn singularity re-solves in a turned camera frame, from the same
    motions object (and gives the answer of a fresh solve there)."""
    rng = np.random.default_rng(11)
    X = geo.make_transform(geo.so3_exp(np.array([[np.pi - 1e-4, 0.0, 0.0]])),
                           np.array([[0.02, 0.01, 0.1]]))[0]
    Y = geo.make_transform(geo.so3_exp(rng.normal(size=(1, 3))), rng.normal(size=(1, 3)))[0]
    G = geo.make_transform(geo.so3_exp(rng.normal(scale=0.6, size=(12, 3))),
                           rng.normal(scale=0.3, size=(12, 3)))
    C = geo.se3_inverse(X)[None] @ geo.se3_inverse(G) @ Y    # G_i X C_i = Y
    calls = _count_constructions(monkeypatch)
    with pytest.warns(axxb_cv.HandEyeWarning, match="turned by Park's estimate"):
        result = axxb_cv.calibrate_hand_eye(G, C, method="tsai")
    assert len(calls) == 1
    np.testing.assert_allclose(result.X, X, atol=1e-8)
