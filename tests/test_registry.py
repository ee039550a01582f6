"""The registry is the single source of truth: one solver function and one row make a method."""
from __future__ import annotations

import cv2
import numpy as np
import pytest

import axxb_cv
from axxb_cv import registry
from axxb_cv.errors import InvalidInputError
from axxb_cv.synthetic import random_scene


def toy_solver(A, B):
    """A toy method: Park's closed form on explicit motions (normalised units)."""
    X = axxb_cv.solve_axxb(A, B, method="park")
    return X[:3, :3], X[:3, 3], {"toy": True}


@pytest.fixture
def toy():
    method = axxb_cv.register_method("toy", 1000, toy_solver, "motions", separable=True)
    yield method
    registry.unregister_method("toy")


def test_a_toy_method_runs_through_every_entry_point(toy):
    scene = random_scene(8, rotation_noise=1e-3, translation_noise=1e-3, random_state=3)
    park = axxb_cv.calibrate_hand_eye(scene.T_gripper2base, scene.T_target2cam, method="park")
    # The pythonic entry, by name and by code, with residuals and covariance.
    result = axxb_cv.calibrate_hand_eye(scene.T_gripper2base, scene.T_target2cam, method="toy")
    assert result.method == "toy" and result.extras == {"toy": True}
    np.testing.assert_allclose(result.X, park.X, atol=1e-9)
    assert result.covariance.shape == (6, 6)
    # The OpenCV façade, by code.
    R, t = axxb_cv.calibrateHandEye(*scene.cv2_args(), method=1000)
    np.testing.assert_allclose(R, park.R, atol=1e-9)
    # Relative motions.
    G, C = scene.T_gripper2base, scene.T_target2cam
    A = np.linalg.inv(G[1:]) @ G[:-1]
    B = C[1:] @ np.linalg.inv(C[:-1])
    np.testing.assert_allclose(axxb_cv.solve_axxb(A, B, method="TOY"),
                               axxb_cv.solve_axxb(A, B, method="park"), atol=1e-9)
    # Derived views see it.
    assert axxb_cv.METHOD_NAMES[1000] == "toy" and "toy" in axxb_cv.available_methods()


def test_removed_methods_are_gone(toy):
    registry.unregister_method("toy")
    with pytest.raises(InvalidInputError, match="not a known hand-eye method"):
        axxb_cv.calibrate_hand_eye(np.tile(np.eye(4), (3, 1, 1)), np.tile(np.eye(4), (3, 1, 1)),
                                   method="toy")
    registry.register_method("toy", 1000, toy_solver, "motions")   # for the fixture's teardown


@pytest.mark.parametrize("args, match", [
    (("park", 1000, toy_solver, "motions"), "taken"),
    (("toy2", 1, toy_solver, "motions"), "taken"),
    (("Toy", 1001, toy_solver, "motions"), "lower-case identifier"),
    (("toy2", 1001, toy_solver, "matrices"), "kind="),
])
def test_bad_registrations_are_refused(args, match):
    with pytest.raises(InvalidInputError, match=match):
        axxb_cv.register_method(*args)


def test_constants_derive_from_the_rows():
    for method in registry.methods():
        assert getattr(axxb_cv, f"CALIB_HAND_EYE_{method.name.upper()}") == method.code
        assert axxb_cv.METHOD_NAMES[method.code] == method.name
    assert [axxb_cv.CALIB_HAND_EYE_TSAI, axxb_cv.CALIB_HAND_EYE_PARK, axxb_cv.CALIB_HAND_EYE_HORAUD,
            axxb_cv.CALIB_HAND_EYE_ANDREFF, axxb_cv.CALIB_HAND_EYE_DANIILIDIS] == [0, 1, 2, 3, 4]
    assert axxb_cv.CALIB_HAND_EYE_DANIILIDIS == cv2.CALIB_HAND_EYE_DANIILIDIS


def test_every_built_in_row_is_registered_with_all_its_properties():
    # A property dropped on registration silently takes its default (it once did: the
    # maximum-likelihood solver then never learnt the setup for the robot's noise).
    for row in registry._BUILT_IN:
        assert registry.get_method(row.name) == row
    assert registry.get_method("maximum_likelihood").takes_setup


def test_the_pythonic_entry_passes_its_setup_to_a_method_that_takes_it(monkeypatch):
    seen = []
    import axxb_cv.solvers.maximum_likelihood as ml

    real = ml.solve_maximum_likelihood

    def spy(motions, **options):
        seen.append(options.get("setup"))
        return real(motions, **options)

    monkeypatch.setattr(ml, "solve_maximum_likelihood", spy)
    scene = random_scene(8, setup="eye_to_hand", rotation_noise=1e-3, translation_noise=1e-3,
                         random_state=2)
    axxb_cv.calibrate_hand_eye(scene.T_gripper2base, scene.T_target2cam, setup="eye_to_hand")
    assert seen == ["eye_to_hand"]


def test_kinds_are_a_closed_set():
    assert {k.value for k in registry.Kind} == {"pairs", "motions", "sets", "poses"}
    assert all(isinstance(m.kind, registry.Kind) for m in registry.methods())
