"""The registry is the single source of truth: one solver function and one row make a method."""
from __future__ import annotations

import cv2
import numpy as np
import pytest

import axxb_cv
from axxb_cv import registry
from axxb_cv.errors import InvalidInputError
from axxb_cv.geometry import se3_inverse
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
        assert registry.get_method(row.name, row.problem) == row
    assert registry.get_method("maximum_likelihood").takes_setup
    # Each problem has its own table: the same name, two methods.
    robot_world = registry.get_method("maximum_likelihood", "robot_world")
    assert robot_world.problem is registry.Problem.ROBOT_WORLD and not robot_world.takes_setup
    assert robot_world.kind is registry.Kind.POSES


def test_the_pythonic_entry_passes_its_setup_to_a_method_that_takes_it(monkeypatch):
    seen = []
    import axxb_cv.solvers._maximum_likelihood as ml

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
    assert {k.value for k in registry.Kind} == {"pairs", "motions", "sets", "poses", "pose_parts"}
    assert {p.value for p in registry.Problem} == {"hand_eye", "robot_world"}
    for problem, kinds in registry.KINDS.items():
        assert all(m.kind in kinds for m in registry.methods(problem))
    assert registry.Kind.POSE_PARTS not in registry.KINDS["hand_eye"]


# ----------------------------------------------------------------------------- robot-world rows

def toy_robot_world_solver(RA, tA, RB, tB):
    """A toy robot-world method: Shah's closed form on the poses' parts."""
    from axxb_cv.robot_world import solve_shah

    X, Z, _ = solve_shah(RA, tA, RB, tB)
    return X, Z, {"toy": True}


@pytest.fixture
def toy_robot_world():
    # The same name and code as the hand-eye toy: each problem has its own table.
    method = axxb_cv.register_method("toy", 1000, toy_robot_world_solver, "pose_parts",
                                     problem="robot_world")
    yield method
    registry.unregister_method("toy", problem="robot_world")


def test_a_toy_robot_world_method_runs_through_every_robot_world_entry_point(toy_robot_world, toy):
    from axxb_cv import robot_world as rw
    from axxb_cv.synthetic import opencv_robot_world_scene

    scene = opencv_robot_world_scene(8, noise=True, random_state=3)
    A, B = scene.T_world2cam, scene.T_base2gripper
    shah = rw.calibrate_robot_world_hand_eye(A, B, method="shah")
    # The pythonic entry, by name and by its constant's name, with residuals and the closed
    # forms' covariance (the toy reports none of its own).
    for method in ("toy", "CALIB_ROBOT_WORLD_HAND_EYE_TOY", 1000):
        result = rw.calibrate_robot_world_hand_eye(A, B, method=method)
        assert result.method == "toy" and result.extras == {"toy": True}
        np.testing.assert_allclose(result.X, shah.X, atol=1e-12)
        np.testing.assert_allclose(result.covariance, shah.covariance, rtol=1e-9, atol=1e-18)
    # The OpenCV façade, by code.
    out = rw.calibrateRobotWorldHandEye(*scene.cv2_args(), method=1000)
    np.testing.assert_allclose(out[2], shah.Z[:3, :3], atol=1e-12)
    # Derived views see it; the hand-eye toy of the same name and code is another method.
    assert axxb_cv.ROBOT_WORLD_METHOD_NAMES[1000] == "toy"
    assert "toy" in registry.available_methods("robot_world")
    assert registry.get_method("toy").function is toy_solver
    assert registry.get_method("toy", "robot_world").function is toy_robot_world_solver
    # And so does patch_cv2.
    axxb_cv.patch_cv2()
    try:
        assert cv2.CALIB_ROBOT_WORLD_HAND_EYE_TOY == 1000 == cv2.CALIB_HAND_EYE_TOY
    finally:
        axxb_cv.unpatch_cv2()
    assert not hasattr(cv2, "CALIB_ROBOT_WORLD_HAND_EYE_TOY")


def test_a_robot_world_solvers_covariance_is_the_results(toy_robot_world):
    from axxb_cv import robot_world as rw
    from axxb_cv.synthetic import opencv_robot_world_scene

    def with_covariance(A, B):
        X, Z, _ = rw.solve_robot_world(A, B, "shah")
        return X, Z, {"covariance_XZ": np.eye(12)}

    registry.register_method("toy_cov", 1001, with_covariance, "poses", problem="robot_world")
    try:
        scene = opencv_robot_world_scene(8, noise=True, random_state=4)
        result = rw.calibrate_robot_world_hand_eye(scene.T_world2cam, scene.T_base2gripper,
                                                   method="toy_cov")
        np.testing.assert_array_equal(result.covariance, np.eye(12))
    finally:
        registry.unregister_method("toy_cov", problem="robot_world")


def test_removed_robot_world_methods_are_gone(toy_robot_world):
    from axxb_cv import robot_world as rw

    registry.unregister_method("toy", problem="robot_world")
    with pytest.raises(InvalidInputError, match="not a known robot-world method"):
        rw.robot_world_method_name("toy")
    with pytest.raises(InvalidInputError, match="built in"):
        registry.unregister_method("shah", problem="robot_world")
    registry.register_method("toy", 1000, toy_robot_world_solver, "pose_parts",
                             problem="robot_world")   # for the fixture's teardown


@pytest.mark.parametrize("args, properties, match", [
    (("shah", 1000, toy_robot_world_solver, "pose_parts"), {}, "taken"),
    (("toy2", 101, toy_robot_world_solver, "pose_parts"), {}, "taken"),
    (("toy2", 1001, toy_robot_world_solver, "pairs"), {},
     r"kind='pairs'; expected one of \['poses', 'pose_parts'\]"),
    (("toy2", 1001, toy_robot_world_solver, "pose_parts"), {"separable": True}, "hand-eye methods only"),
    (("toy2", 1001, toy_robot_world_solver, "pose_parts"), {"problem": "world"}, "problem='world'"),
])
def test_bad_robot_world_registrations_are_refused(args, properties, match):
    properties = {"problem": "robot_world", **properties}
    with pytest.raises(InvalidInputError, match=match):
        axxb_cv.register_method(*args, **properties)


def test_a_hand_eye_method_cannot_take_the_robot_world_kind():
    with pytest.raises(InvalidInputError, match=r"kind='pose_parts'; expected one of \['pairs', "):
        axxb_cv.register_method("toy2", 1001, toy_solver, "pose_parts")


@pytest.mark.parametrize("problem", ["hand_eye", "robot_world"])
def test_bools_are_no_method_codes(problem):
    # cv2 refuses them for both functions ("must be integer, not bool").
    with pytest.raises(InvalidInputError, match="method=True is not a known"):
        registry.method_name(True, problem)


@pytest.mark.parametrize("problem, method, data", [("hand_eye", "kronecker", "A"),
                                                    ("robot_world", "shah", "RA"),
                                                    ("robot_world", "li", "tB")])
def test_an_option_naming_a_solvers_data_is_refused_by_name(problem, method, data):
    # One check of the options for both problems: a name the solver's data take is no option
    # (an InvalidInputError listing the options, never a TypeError from the call).
    from axxb_cv.synthetic import opencv_robot_world_scene

    scene = opencv_robot_world_scene(8, random_state=5)
    A, B = scene.T_world2cam, scene.T_base2gripper
    match = rf"unknown option\(s\) \['{data}'\] for method '{method}'"
    with pytest.raises(InvalidInputError, match=match):
        if problem == "hand_eye":
            axxb_cv.calibrate_hand_eye(se3_inverse(B), A, method=method, **{data: 1})
        else:
            axxb_cv.calibrate_robot_world_hand_eye(A, B, method=method, **{data: 1})

