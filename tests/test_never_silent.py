"""Every entry point says when it can tell its answer is wrong, and stays quiet when it is right.

The mistakes users make with hand-eye data, each applied to the arguments as the user passes
them, through the four entry points (``calibrateHandEye``, ``calibrateRobotWorldHandEye``,
``calibrate_hand_eye``, ``calibrate_robot_world_hand_eye``): lengths in different units,
rotation vectors in degrees, Euler angles passed as rotation vectors, poses shuffled or
shifted by one, motions that hardly rotate, rotation axes within 1.6 deg of each other.  Each
must give a :class:`HandEyeWarning` (the façades keep cv2's answer) or a named error whose
message names the cause; the pythonic entries also list it in ``result.diagnostics``.

The thresholds behind the checks were set on other seeds (scenes 0-59 of the rig simulator and
the real recordings); the scenes here use seeds from 1000.
"""
from __future__ import annotations

import warnings

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import axxb_cv
from axxb_cv import geometry as geo
from axxb_cv.errors import DegenerateMotionError, HandEyeWarning
from axxb_cv._input_mistakes import INCONSISTENT_PREFIX
from axxb_cv.synthetic import random_rig_scene, random_scene

PYTHONIC_ENTRIES = ("calibrate_hand_eye", "calibrate_robot_world_hand_eye")
CV2_METHODS = ["tsai", "park", "horaud", "andreff", "daniilidis"]
PYTHONIC_METHODS = ["tsai", "park", "daniilidis", "andreff", "maximum_likelihood"]
ROBOT_WORLD_METHODS = ["shah", "li", "maximum_likelihood"]
ENTRY_POINTS = ([("calibrateHandEye", m) for m in CV2_METHODS]
                + [("calibrate_hand_eye", m) for m in PYTHONIC_METHODS]
                + [("calibrateRobotWorldHandEye", m) for m in ("shah", "li")]
                + [("calibrate_robot_world_hand_eye", m) for m in ROBOT_WORLD_METHODS])


# ------------------------------------------------------------------------------ scenes
def _scene(seed, n=12, max_angle_deg=40.0):
    """Eye-in-hand poses (gripper2base G, target2cam C), metres, 1 mrad / 1 mm camera noise."""
    s = random_scene(n, rotation_noise=1e-3, translation_noise=1e-3, max_angle_deg=max_angle_deg,
                     random_state=seed)
    return np.asarray(s.T_gripper2base), np.asarray(s.T_target2cam)


def _near_parallel_scene(seed, n=12, spread_deg=1.6):
    """Gripper rotations about axes within ``spread_deg`` of one direction (a wrist turning)."""
    rng = np.random.default_rng(seed)
    tilt = np.tan(np.radians(spread_deg)) * rng.uniform(0.3, 1.0, n)
    phi = rng.uniform(0, 2 * np.pi, n)
    axes = np.stack([tilt * np.cos(phi), tilt * np.sin(phi), np.ones(n)], axis=1)
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    base = Rotation.from_rotvec([0.4, -0.3, 0.2])
    R = (base * Rotation.from_rotvec(axes * rng.uniform(-1.2, 1.2, n)[:, None])).as_matrix()
    G = geo.make_transform(R, rng.uniform(-0.2, 0.2, (n, 3)) + [0.4, 0.0, 0.5])
    X = geo.make_transform(Rotation.from_rotvec([0.1, 0.2, -0.3]).as_matrix(), [0.03, -0.05, 0.1])
    Y = geo.make_transform(Rotation.from_rotvec([3.0, 0.1, 0.0]).as_matrix(), [0.5, 0.1, 0.0])
    C = geo.se3_inverse(X)[None] @ geo.se3_inverse(G) @ Y[None]
    C[:, :3, 3] += rng.normal(0, 1e-3, (n, 3))
    return G, C


def _rotvecs(T):
    return Rotation.from_matrix(T[:, :3, :3]).as_rotvec()


def _arguments(mistake, robot, camera, seed):
    """The user's rotation arguments (vectors) and translations, with ``mistake`` made.

    ``robot`` and ``camera`` are the two pose lists in the frames the entry point wants.
    """
    rR, rt, cR, ct = _rotvecs(robot), robot[:, :3, 3], _rotvecs(camera), camera[:, :3, 3]
    n = len(robot)
    if mistake == "camera_in_mm":
        ct = 1000 * ct
    elif mistake == "robot_in_mm":
        rt = 1000 * rt
    elif mistake == "degrees":
        rR, cR = np.degrees(rR), np.degrees(cR)
    elif mistake == "euler":
        rR = Rotation.from_rotvec(rR).as_euler("xyz")
        cR = Rotation.from_rotvec(cR).as_euler("xyz")
    elif mistake == "shuffled":
        p = np.random.default_rng(seed).permutation(n)
        cR, ct = cR[p], ct[p]
    elif mistake == "shifted":      # a camera frame missing at the start
        rR, rt, cR, ct = rR[:-1], rt[:-1], cR[1:], ct[1:]
    elif mistake == "shifted_by_two":
        rR, rt, cR, ct = rR[2:], rt[2:], cR[:-2], ct[:-2]
    elif mistake == "reversed":
        cR, ct = cR[::-1], ct[::-1]
    elif mistake == "camera_in_cm":
        ct = 100 * ct
    elif mistake == "robot_in_degrees":
        rR = np.degrees(rR)
    elif mistake in ("robot_quaternion_order", "camera_quaternion_order"):
        # Quaternions stored (w, x, y, z) and read as scipy's (x, y, z, w).
        rot = rR if mistake.startswith("robot") else cR
        q = Rotation.from_rotvec(rot).as_quat(scalar_first=True)
        rot = Rotation.from_quat(q).as_rotvec()
        rR, cR = (rot, cR) if mistake.startswith("robot") else (rR, rot)
    elif mistake == "camera_position":     # -R^T t, the camera's origin in the target frame
        ct = -np.einsum("nba,nb->na", camera[:, :3, :3], ct)
    return rR, rt, cR, ct


def _data(mistake, seed):
    if mistake == "small_rotations":
        return _scene(seed, max_angle_deg=2.0)
    if mistake == "near_parallel_axes":
        return _near_parallel_scene(seed)
    return _scene(seed)


def _call(entry, method, mistake, G, C, seed):
    """Run one entry point on eye-in-hand poses ``G, C`` with ``mistake`` made by the user.

    Returns ``(messages, error)``: the HandEyeWarning texts (plus ``result.diagnostics`` of the
    pythonic entries) and the text of a DegenerateMotionError (or None).
    """
    robot_world = "obot" in entry
    # Robot-world: A = world2cam = target2cam, B = base2gripper = inv(gripper2base).
    robot, camera = (geo.se3_inverse(G), C) if robot_world else (G, C)
    rR, rt, cR, ct = _arguments(mistake, robot, camera, seed)
    messages, error = [], None
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        try:
            if entry == "calibrateHandEye":
                axxb_cv.calibrateHandEye(list(rR), list(rt), list(cR), list(ct), method=method)
            elif entry == "calibrateRobotWorldHandEye":
                axxb_cv.calibrateRobotWorldHandEye(list(cR), list(ct), list(rR), list(rt),
                                                   method=method)
            else:
                # The pythonic entries take matrices: the user converted the vectors as given.
                Tr = geo.make_transform(Rotation.from_rotvec(rR).as_matrix(), rt)
                Tc = geo.make_transform(Rotation.from_rotvec(cR).as_matrix(), ct)
                if entry == "calibrate_hand_eye":
                    result = axxb_cv.calibrate_hand_eye(Tr, Tc, method=method)
                else:
                    result = axxb_cv.calibrate_robot_world_hand_eye(Tc, Tr, method=method)
                messages += list(result.diagnostics)
        except DegenerateMotionError as exc:
            error = str(exc)
    messages += [str(w.message) for w in record if issubclass(w.category, HandEyeWarning)]
    return messages, error


# What the message must name, per mistake; the façades, which see rotation vectors, name the
# unit or the Euler angles themselves.
EXPECTED = {
    "camera_in_mm": ("unit mismatch",),
    "robot_in_mm": ("unit mismatch",),
    "degrees": ("in degrees",),
    "euler": ("Euler angles",),
    "shuffled": (INCONSISTENT_PREFIX,),
    "shifted": ("paired out of order",),
    "shifted_by_two": ("paired out of order",),
    "reversed": ("in reverse order",),
    "camera_in_cm": ("unit mismatch",),
    "robot_in_degrees": ("in degrees",),
    "camera_position": ("X does not fit the motions' translations",),
    "robot_quaternion_order": ("quaternions written scalar-first (w, x, y, z) and read as scalar-last",),
    "camera_quaternion_order": ("quaternions written scalar-first (w, x, y, z) and read as scalar-last",),
    # Tsai's method refuses motions below its informative range with its own error.
    "small_rotations": ("small rotations", "include larger rotations"),
    "near_parallel_axes": ("near-parallel rotation axes",),
}


@pytest.mark.parametrize("entry, method", ENTRY_POINTS)
@pytest.mark.parametrize("mistake", list(EXPECTED))
@pytest.mark.parametrize("seed", [1001, 1002])
def test_a_mistake_is_named(entry, method, mistake, seed):
    G, C = _data(mistake, seed)
    messages, error = _call(entry, method, mistake, G, C, seed)
    expected = EXPECTED[mistake]
    if mistake in ("degrees", "euler", "robot_in_degrees") and entry in PYTHONIC_ENTRIES:
        # A matrix built from the wrong vector: only the disagreeing angles show.
        expected = (INCONSISTENT_PREFIX,)
    said = messages + ([error] if error else [])
    assert any(e in text for text in said for e in expected), (expected, said)
    for text in said:
        assert "poses []" not in text


@pytest.mark.parametrize("entry, method", ENTRY_POINTS)
def test_the_messages_name_the_likely_causes(entry, method):
    # Shuffled poses: no single cause can be proven, so the message lists the usual ones.
    G, C = _scene(1003)
    messages, error = _call(entry, method, "shuffled", G, C, 1003)
    text = " ".join(messages + ([error] if error else []))
    assert "out of order" in text and "different recordings" in text
    if entry.startswith("calibrate_"):
        assert "degrees" in text and "Euler" in text


# ------------------------------------------------------------------- right calls are quiet
def _rig(seed):
    s = random_rig_scene(12, setup="eye_in_hand", random_state=seed)
    return np.asarray(s.T_gripper2base), np.asarray(s.T_target2cam)


@pytest.mark.parametrize("entry, method", ENTRY_POINTS)
@pytest.mark.parametrize("seed", range(1010, 1016))
def test_right_calls_are_quiet(entry, method, seed):
    for G, C in (_scene(seed), _rig(seed)):
        messages, error = _call(entry, method, None, G, C, seed)
        assert error is None and messages == [], messages


@pytest.mark.parametrize("scale", [1.0, 1000.0])
@pytest.mark.parametrize("method", CV2_METHODS)
def test_the_facade_returns_cv2s_answer_while_it_warns(method, scale):
    cv2 = pytest.importorskip("cv2")
    G, C = _scene(1004)
    rR, rt, cR, ct = _arguments("camera_in_mm", G, C, 1004)
    rt = rt * scale
    ct = ct * scale
    with pytest.warns(HandEyeWarning, match="unit mismatch"):
        try:
            R, t = axxb_cv.calibrateHandEye(list(rR), list(rt), list(cR), list(ct), method=method)
        except DegenerateMotionError as exc:    # Andreff: its rotation block is singular
            assert "unit mismatch" in str(exc)
            warnings.warn("unit mismatch (raised)", HandEyeWarning)
            return
    code = getattr(cv2, f"CALIB_HAND_EYE_{method.upper()}")
    R_cv, t_cv = cv2.calibrateHandEye(list(rR), list(rt), list(cR), list(ct), method=code)
    if method in ("tsai", "park", "horaud"):
        # Andreff's and Daniilidis' are unit-normalised: theirs are not cv2's on bad units.
        np.testing.assert_allclose(R, R_cv, atol=1e-6)
        np.testing.assert_allclose(t, t_cv, rtol=1e-6, atol=1e-6 * scale)


# ---------------------------------------------------------------------------- the commands
@pytest.mark.parametrize("mistake", ["camera_in_mm", "shuffled", None])
def test_python_m_axxb_cv_prints_each_diagnostic_once(mistake, tmp_path, capsys):
    import json

    from axxb_cv.__main__ import main

    G, C = _scene(1005)
    rR, rt, cR, ct = _arguments(mistake, G, C, 1005)
    path = tmp_path / "recording.json"
    path.write_text(json.dumps({
        "T_gripper2base": geo.make_transform(Rotation.from_rotvec(rR).as_matrix(), rt).tolist(),
        "T_target2cam": geo.make_transform(Rotation.from_rotvec(cR).as_matrix(), ct).tolist()}))
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        assert main([str(path), "--method", "park"]) == 0
    out, err = capsys.readouterr()
    lines = [line for line in (out + err).splitlines() if line.startswith("warning:")]
    assert not [w for w in record if issubclass(w.category, HandEyeWarning)]   # printed, not also warned
    if mistake is None:
        assert lines == []
    else:
        expected = EXPECTED[mistake][0]
        assert len([line for line in lines if expected in line]) == 1, lines


@pytest.mark.parametrize("kind", ["single_axis", "translation_only"])
def test_the_facade_names_a_scara_or_gantry_and_where_to_go(kind):
    from axxb_cv.synthetic import parallel_axis_scene, pure_translation_scene

    make = parallel_axis_scene if kind == "single_axis" else pure_translation_scene
    scene = make(10, rotation_noise=1e-3, translation_noise=1e-3, random_state=1006)
    with pytest.raises(DegenerateMotionError) as info:
        axxb_cv.calibrateHandEye(*scene.cv2_args(), method="park")
    text = str(info.value)
    assert "X_prior" in text and "solve_restricted" in text
    assert ("one axis only" if kind == "single_axis" else "only translates") in text
