"""Pose streams, their interpolation, the motion invariants, and the CSV / TUM files.

Interpolation is checked against motions it must reproduce exactly (constant body angular
velocity with linear translation: SLERP + linear is exact there), against scipy's Slerp,
and against the simulator's exact trajectory.  Every file rule has a malformed file that
breaks it, and the message must name the file, the line and the rule.
"""
from __future__ import annotations

import os
import warnings

import numpy as np
import pytest
from scipy.spatial.transform import Rotation, Slerp

from axxb_cv import geometry as geo
from axxb_cv.errors import InvalidInputError
from axxb_cv.association import PoseFileError, PoseFileWarning, PoseStream, read_poses, write_poses
from axxb_cv.invariants import screw_invariants
from axxb_cv.association._invariants import windowed_invariants
from axxb_cv.invariants import relative_invariants
from axxb_cv.association.options import cli_text
from axxb_cv.synthetic import simulate_streams

from axxb_datasets import load_eth_streams, require

# float64 rounding through a few products of rotations: 1e-12 leaves room for 1e3 ulps.
EXACT = 1e-12


def _random_transforms(rng, n, spread=1.0):
    q = rng.normal(size=(n, 4))
    return geo.make_transform(geo.matrix_from_quat(q / np.linalg.norm(q, axis=1, keepdims=True)),
                              rng.normal(0.0, spread, (n, 3)))


def _constant_twist_stream(t):
    """``T(t) = T0 [exp(t omega), t v]``: constant body angular velocity, linear translation."""
    T0 = geo.make_transform(geo.so3_exp(np.array([0.3, -0.2, 0.9])), np.array([0.1, 0.2, 0.3]))
    omega, v = np.array([0.4, -1.1, 0.7]), np.array([0.05, -0.02, 0.08])
    R = T0[:3, :3] @ geo.so3_exp(t[:, None] * omega)
    p = T0[:3, 3] + t[:, None] * v
    return geo.make_transform(R, p)


# ----------------------------------------------------------------------------------
# PoseStream
# ----------------------------------------------------------------------------------
class TestPoseStream:
    def test_holds_float64_arrays_and_derives_period_rate_gaps(self):
        t = np.array([0.0, 0.01, 0.02, 0.03, 0.5, 0.51, 0.52])
        s = PoseStream(t, _constant_twist_stream(t), name="hand")
        assert s.t.dtype == np.float64 and s.T.shape == (7, 4, 4)
        assert s.period == pytest.approx(0.01)
        assert s.rate == pytest.approx(100.0)
        assert s.max_gap == pytest.approx(0.05)  # 5 median periods
        np.testing.assert_allclose(s.gaps, [[0.03, 0.5]])
        assert s.duration == pytest.approx(0.52) and len(s) == 7

    @pytest.mark.parametrize("t, T, match", [
        ([0.0], None, "at least 2"),
        ([0.0, 0.1, 0.1], None, r"t\[2\] = 0.1 is not after"),
        ([0.0, 0.2, 0.1], None, r"t\[2\] = 0.1 is not after"),
        ([0.0, np.nan, 0.2], None, r"t\[1\] = nan"),
        ([[0.0, 0.1]], None, "shape"),
        ([0.0, 0.1, 0.2], "short", "3 timestamps but 2 transforms"),
        ([0.0, 0.1, 0.2], "scaled", "not a rotation"),
    ])
    def test_rejects_bad_input_naming_what_and_where(self, t, T, match):
        n = np.asarray(t).size
        if T is None:
            T = np.tile(np.eye(4), (max(n, 1), 1, 1))
        elif T == "short":
            T = np.tile(np.eye(4), (2, 1, 1))
        elif T == "scaled":
            T = np.tile(np.eye(4), (3, 1, 1))
            T[1, :3, :3] *= 1.1
        with pytest.raises(InvalidInputError, match=match):
            PoseStream(t, T, name="hand")

    @pytest.mark.parametrize("max_gap", [0.0, -1.0, np.inf, np.nan])
    def test_rejects_bad_max_gap(self, max_gap):
        with pytest.raises(InvalidInputError, match="max_gap"):
            PoseStream([0.0, 1.0], np.tile(np.eye(4), (2, 1, 1)), max_gap=max_gap)

    def test_slice_inverted_shifted(self):
        t = np.linspace(0.0, 1.0, 101)
        s = PoseStream(t, _constant_twist_stream(t))
        part = s.slice(0.25, 0.5)
        assert part.t[0] == pytest.approx(0.25) and part.t[-1] == pytest.approx(0.5) and len(part) == 26
        np.testing.assert_allclose(s.inverted().T @ s.T, np.tile(np.eye(4), (101, 1, 1)), atol=EXACT)
        np.testing.assert_allclose(s.shifted(2.5).t, t + 2.5)
        with pytest.raises(InvalidInputError, match="holds 1 sample"):
            s.slice(0.5, 0.505)


class TestInterpolation:
    def test_exact_at_samples_and_for_constant_twist(self):
        rng = np.random.default_rng(0)
        t = np.cumsum(rng.uniform(0.005, 0.015, 200))  # irregular sampling
        s = PoseStream(t, _constant_twist_stream(t))
        T_at, ok = s.interpolate(t)
        assert ok.all()
        np.testing.assert_allclose(T_at, s.T, atol=EXACT)
        tq = rng.uniform(t[0], t[-1], 500)
        T_q, ok = s.interpolate(tq)
        assert ok.all()
        # SLERP of a constant body angular velocity and linear translation is exact.
        np.testing.assert_allclose(T_q, _constant_twist_stream(tq), atol=EXACT)

    def test_matches_scipy_slerp_on_random_rotations(self):
        rng = np.random.default_rng(1)
        t = np.sort(rng.uniform(0.0, 10.0, 50))
        T = _random_transforms(rng, 50)
        # Random rotations: neighbours up to pi apart, the hard case for sign handling.
        s = PoseStream(t, T, max_gap=100.0)
        tq = rng.uniform(t[0], t[-1], 300)
        T_q, ok = s.interpolate(tq)
        assert ok.all()
        ref = Slerp(t, Rotation.from_matrix(T[:, :3, :3]))(tq).as_matrix()
        np.testing.assert_allclose(T_q[:, :3, :3], ref, atol=1e-10)
        k = np.searchsorted(t, tq) - 1
        u = (tq - t[k]) / (t[k + 1] - t[k])
        np.testing.assert_allclose(T_q[:, :3, 3], (1 - u)[:, None] * T[k, :3, 3] + u[:, None] * T[k + 1, :3, 3],
                                   atol=EXACT)

    def test_no_extrapolation_and_gaps_stay_gaps(self):
        t = np.concatenate([np.arange(0.0, 1.0, 0.01), np.arange(3.0, 4.0, 0.01)])  # 2 s gap
        s = PoseStream(t, _constant_twist_stream(t))
        tq = np.array([-0.001, 0.0, 0.5, 0.99, 1.5, 2.99, 3.0, 3.5, 3.98, 4.5])
        T_q, ok = s.interpolate(tq)
        np.testing.assert_array_equal(ok, [False, True, True, True, False, False, True, True, True, False])
        assert np.isnan(T_q[~ok]).all() and np.isfinite(T_q[ok]).all()
        # margin: clearance from the ends and from the gap
        ok_m = s.valid_at(tq, margin=0.02)
        np.testing.assert_array_equal(ok_m, [False, False, True, False, False, False, False, True, False, False])

    def test_simulated_stream_interpolates_the_true_trajectory(self):
        hand, _, truth = simulate_streams(20.0, hand_rate=100.0, jitter=0.0, drop_fraction=0.05, gap_duration=0.0,
                                          rotation_noise_deg=0.0, translation_noise=0.0, random_state=3)
        tq = np.random.default_rng(4).uniform(hand.start, hand.end, 400)
        T_q, ok = hand.interpolate(tq)
        T_true = truth.gripper2base(tq - truth.hand_time_origin)
        rot = geo.rotation_distance_deg(T_q[ok, :3, :3], T_true[ok, :3, :3])
        trans = np.linalg.norm(T_q[ok, :3, 3] - T_true[ok, :3, 3], axis=1)
        # Chord error of SLERP / linear interpolation: |acceleration| h^2 / 8 with h up to 2
        # periods (dropped samples) and accelerations up to ~5 rad/s^2 and ~1.3 m/s^2 for this
        # trajectory (4 waves of up to 0.4 Hz per axis): 2.5e-4 rad = 0.014 deg, 7e-5 m.
        assert rot.max() < 0.015 and trans.max() < 1e-4


# ----------------------------------------------------------------------------------
# invariants
# ----------------------------------------------------------------------------------
class TestInvariants:
    def test_conjugation_and_inversion_keep_angle_and_pitch(self):
        rng = np.random.default_rng(5)
        B = _random_transforms(rng, 100, spread=0.3)
        X = _random_transforms(rng, 1)[0]
        A = X @ B @ geo.se3_inverse(X)
        for M in (A, geo.se3_inverse(B)):
            angle, pitch = screw_invariants(M)
            angle_B, pitch_B = screw_invariants(B)
            np.testing.assert_allclose(angle, angle_B, atol=1e-10)
            # Near pi the axis sign (and so the sign of the pitch) is a convention.
            keep = angle_B < np.pi - 1e-3
            np.testing.assert_allclose(pitch[keep], pitch_B[keep], rtol=1e-8, atol=1e-10)

    def test_textbook_screw(self):
        # 90 deg about z with 0.3 along z: angle pi/2, translation along the axis 0.3.
        T = geo.make_transform(geo.so3_exp(np.array([0.0, 0.0, np.pi / 2])), np.array([1.0, 2.0, 0.3]))
        angle, pitch = screw_invariants(T[None])
        assert angle[0] == pytest.approx(np.pi / 2, abs=1e-14)
        assert pitch[0] == pytest.approx(0.3, abs=1e-14)

    def test_quaternion_kernel_matches_screw_invariants(self):
        rng = np.random.default_rng(8)
        T1, T2 = _random_transforms(rng, 200, 0.5), _random_transforms(rng, 200, 0.5)
        angle, d, s = relative_invariants(geo.quat_from_matrix(T1[:, :3, :3]), T1[:, :3, 3],
                                          geo.quat_from_matrix(T2[:, :3, :3]), T2[:, :3, 3])
        ref_angle, ref_d = screw_invariants(geo.se3_inverse(T1) @ T2)
        np.testing.assert_allclose(angle, ref_angle, atol=1e-10)
        keep = ref_angle < np.pi - 1e-3  # the sign of d at pi is a convention
        np.testing.assert_allclose(d[keep], ref_d[keep], atol=1e-9)
        np.testing.assert_allclose(s, np.sin(angle / 2) * d, atol=1e-12)

    def test_windowed_signals_of_hand_and_eye_coincide_at_the_true_offset(self):
        hand, eye, truth = simulate_streams(20.0, delta=3.0, jitter=0.0, drop_fraction=0.0, gap_duration=0.0,
                                            rotation_noise_deg=0.0, translation_noise=0.0, random_state=6)
        te = eye.t[10:-60]
        a_e, d_e, s_e, v_e = windowed_invariants(eye, te, 0.5)
        a_h, d_h, s_h, v_h = windowed_invariants(hand, te + truth.delta, 0.5)
        assert v_e.all() and v_h.all()
        # Both are interpolated (30 Hz eye, 100 Hz hand): chord errors of ~1e-4 rad.
        np.testing.assert_allclose(a_h, a_e, atol=1e-3)
        np.testing.assert_allclose(s_h, s_e, atol=1e-4)


# ----------------------------------------------------------------------------------
# files
# ----------------------------------------------------------------------------------
def _write(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text)
    return path


ROW1 = "1.0,0.1,0.2,0.3,0,0,0,1"
ROW2 = "2.0,0.2,0.3,0.4,0,0,0.6,0.8"

MALFORMED = [
    # (file name, content, line, fragment of the rule)
    ("short.csv", f"{ROW1}\n2.0,0.2,0.3,0.4,0,0,0\n", 2,
     "expected 8 comma-separated numbers (t, x, y, z, qx, qy, qz, qw), got 7"),
    ("long.csv", f"{ROW1}\n{ROW2},5\n", 2, "got 9"),
    ("word.csv", f"t,x,y,z,qx,qy,qz,qw\n{ROW1}\n2.0,0.2,abc,0.4,0,0,0,1\n", 3, "field 3 (y) is 'abc', not a number"),
    ("empty_field.csv", f"{ROW1}\n2.0,0.2,,0.4,0,0,0,1\n", 2, "field 3 (y) is empty"),
    ("nan.csv", f"{ROW1}\n2.0,nan,0.3,0.4,0,0,0,1\n", 2, "field 2 (x) is nan; values must be finite"),
    ("inf.csv", f"{ROW1}\n2.0,0.2,0.3,inf,0,0,0,1\n", 2, "field 4 (z) is inf"),
    # A stamp far behind (3 or more sample periods): a concatenated or corrupted file.  (A
    # small disorder is sorted with a warning, tests/test_stream_files.py.)
    ("decreasing.csv", f"{ROW1}\n{ROW2}\n3.0,0,0,0,0,0,0,1\n4.0,0,0,0,0,0,0,1\n0.5,0,0,0,0,0,0,1\n", 5,
     "timestamp 0.5 is 3.5 s (3.5 median sample periods of 1 s) before the timestamp 4.0 of line 4"),
    ("repeated.csv", f"{ROW1}\n{ROW1}\n", 2, "timestamp 1.0 equals the previous one 1.0"),
    ("zero_quaternion.csv", f"{ROW1}\n2.0,0.2,0.3,0.4,0,0,0,0\n", 2, "has norm 0; it is not a rotation"),
    ("tum_line_in_csv.csv", f"{ROW1}\n2.0 0.2 0.3 0.4 0 0 0 1\n", 2, "whitespace-separated: a TUM file?"),
    ("csv_line_in_tum.txt", "1.0 0.1 0.2 0.3 0 0 0 1\n2.0,0.2,0.3,0.4,0,0,0,1\n", 2, "has commas: a CSV file?"),
    ("tum_header.txt", "timestamp tx ty tz qx qy qz qw\n1.0 0.1 0.2 0.3 0 0 0 1\n", 1, "the TUM format has no header"),
    ("header_7.csv", f"t,x,y,z,qx,qy,qz\n{ROW1}\n{ROW2}\n", 1, "the header has 7 names; expected 8"),
    ("header_partial.csv", f"t,qx,foo,z,x,qy,qz,qw\n{ROW1}\n{ROW2}\n", 1, "not every column could be named"),
    ("mixed_first_line.csv", f"1.0,0.1,zz,0.3,0,0,0,1\n{ROW2}\n", 1, "field 3 (y) is 'zz'"),
    ("one_row.csv", f"{ROW1}\n", None, "1 pose line(s); a stream needs at least 2"),
    ("empty.csv", "", None, "no pose lines"),
    ("only_comments.csv", "# nothing here\n\n   \n", None, "no pose lines"),
]


class TestReadPoses:
    @pytest.mark.parametrize("name, text, line, rule", MALFORMED, ids=[m[0] for m in MALFORMED])
    def test_malformed_file_names_file_line_and_rule(self, tmp_path, name, text, line, rule):
        path = _write(tmp_path, name, text)
        with pytest.raises(PoseFileError) as info:
            read_poses(path, format="tum" if name.endswith(".txt") else "auto")
        err = info.value
        assert isinstance(err, InvalidInputError) and isinstance(err, ValueError)
        assert err.path == str(path) and err.line == line
        assert rule in err.rule
        where = f"{path}:{line}: " if line is not None else f"{path}: "
        assert str(err).startswith(where)

    @pytest.mark.parametrize("name, text, fmt, library, flag", [
        ("tum_line_in_csv.csv", f"{ROW1}\n2.0 0.2 0.3 0.4 0 0 0 1\n", "auto", "pass format='tum'", "pass --format tum"),
        ("csv_line_in_tum.txt", "1.0 0.1 0.2 0.3 0 0 0 1\n2.0,0.2,0.3,0.4,0,0,0,1\n", "tum", "pass format='csv'",
         "pass --format csv"),
    ])
    def test_format_hint_in_library_and_flag_spelling(self, tmp_path, name, text, fmt, library, flag):
        with pytest.raises(PoseFileError) as info:
            read_poses(_write(tmp_path, name, text), format=fmt)
        assert library in str(info.value) and library in info.value.rule
        assert flag in cli_text(info.value) and "format=" not in cli_text(info.value)

    def test_missing_and_binary_files(self, tmp_path):
        with pytest.raises(PoseFileError, match="cannot read the file"):
            read_poses(tmp_path / "absent.csv")
        path = tmp_path / "binary.csv"
        path.write_bytes(b"\xff\xfe\x00\x01")
        with pytest.raises(PoseFileError, match="not a UTF-8 text file"):
            read_poses(path)

    @pytest.mark.parametrize("text, fmt", [
        ("1.0,0.1,0.2,0.3,0,0,0,1\n2.0,0.2,0.3,0.4,0,0,0.6,0.8\n", "auto"),  # no header
        ("1.0, 0.1, 0.2, 0.3, 0, 0, 0, 1\n2.0, 0.2, 0.3, 0.4, 0, 0, 0.6, 0.8\n", "csv"),  # ETH: comma + space
        ("t,x,y,z,qx,qy,qz,qw\n1.0,0.1,0.2,0.3,0,0,0,1\n2.0,0.2,0.3,0.4,0,0,0.6,0.8\n", "auto"),
        ("# c\n1.0,0.1,0.2,0.3,0,0,0,1\n  \n\n2.0,0.2,0.3,0.4,0,0,0.6,0.8  # note\n", "csv"),
        ("timestamp,qw,qx,qy,qz,x,y,z\n1.0,1,0,0,0,0.1,0.2,0.3\n2.0,0.8,0,0,0.6,0.2,0.3,0.4\n", "auto"),  # reordered
        ("# TUM\n1.0 0.1 0.2 0.3 0 0 0 1\n2.0\t0.2 0.3 0.4 0 0 0.6 0.8\n", "auto"),
        ("1.0 0.1 0.2 0.3 0 0 0 1\n2.0 0.2 0.3 0.4 0 0 0.6 0.8\n", "tum"),
    ])
    def test_accepted_layouts_give_the_same_poses(self, tmp_path, text, fmt):
        s = read_poses(_write(tmp_path, "poses.txt", text), format=fmt)
        np.testing.assert_array_equal(s.t, [1.0, 2.0])
        np.testing.assert_allclose(s.positions, [[0.1, 0.2, 0.3], [0.2, 0.3, 0.4]], atol=1e-15)
        # (qx, qy, qz, qw) = (0, 0, 0.6, 0.8): about z by 2 atan2(0.6, 0.8).
        np.testing.assert_allclose(s.T[1, :3, :3], geo.so3_exp(np.array([0.0, 0.0, 2 * np.arctan2(0.6, 0.8)])),
                                   atol=1e-15)

    def test_non_unit_quaternions_are_normalised_with_a_warning(self, tmp_path):
        path = _write(tmp_path, "q.csv", "1.0,0,0,0,0,0,0,1\n2.0,0,0,0,0,0,1.2,1.6\n3.0,0,0,0,0,0,0,1.0000001\n")
        with pytest.warns(PoseFileWarning, match=r"q.csv:2: 1 quaternion\(s\) far from unit norm .* up to 1"):
            s = read_poses(path)
        np.testing.assert_allclose(s.T[1, :3, :3], geo.so3_exp(np.array([0.0, 0.0, 2 * np.arctan2(0.6, 0.8)])),
                                   atol=1e-15)

    def test_nanosecond_stamps_are_flagged_and_time_scale_converts(self, tmp_path):
        path = _write(tmp_path, "ns.csv", "1403636579758555392,0,0,0,0,0,0,1\n1403636579763555584,0,0,0,0,0,0,1\n")
        with pytest.warns(PoseFileWarning, match="time_scale=1e-9") as record:
            read_poses(path)
        # The command line knows which file it reads, hence which of its flags to name.
        (w,) = [r.message for r in record if "time_scale" in str(r.message)]
        assert cli_text(w, stream="eye").endswith("pass --eye-time-scale 1e-9")
        assert cli_text(w).endswith("pass --time-scale 1e-9")
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            s = read_poses(path, time_scale=1e-9)
        assert s.period == pytest.approx(0.005, abs=1e-6)

    def test_bad_arguments(self, tmp_path):
        path = _write(tmp_path, "p.csv", f"{ROW1}\n{ROW2}\n")
        with pytest.raises(InvalidInputError, match="format='xml'"):
            read_poses(path, format="xml")
        with pytest.raises(InvalidInputError, match="time_scale"):
            read_poses(path, time_scale=0)

    def test_eth_files_read_like_the_dataset_loader(self):
        folder = require("eth")
        t_hand, T_hand, t_eye, T_eye = load_eth_streams()
        hand = read_poses(folder / "robot_arm_complete_bag_color_and_ir_base_link_sr300_hinge.csv")
        eye = read_poses(folder / "robot_arm_complete_bag_color_and_ir_target_ir.csv")
        assert len(hand) == 2817 and len(eye) == 1703
        np.testing.assert_array_equal(hand.t, t_hand)
        np.testing.assert_allclose(hand.T, T_hand, atol=1e-14)
        np.testing.assert_allclose(eye.T, T_eye, atol=1e-14)


class TestWritePoses:
    @pytest.mark.parametrize("fmt, kwargs", [("csv", {}), ("csv", {"header": False, "separator": ", "}),
                                             ("tum", {})])
    def test_round_trip_is_exact(self, tmp_path, fmt, kwargs):
        rng = np.random.default_rng(7)
        t = 1.7e9 + np.cumsum(rng.uniform(0.009, 0.011, 100))
        s = PoseStream(t, _random_transforms(rng, 100))
        path = tmp_path / f"out.{fmt}"
        write_poses(path, s, format=fmt, **kwargs)
        back = read_poses(path)  # auto-detected
        np.testing.assert_array_equal(back.t, s.t)  # %.17g round-trips float64 exactly
        np.testing.assert_allclose(back.T, s.T, atol=1e-15)

    def test_atomic_failure_keeps_the_old_file_and_leaves_no_temporary(self, tmp_path, monkeypatch):
        t = np.linspace(0.0, 1.0, 11)
        s = PoseStream(t, _constant_twist_stream(t))
        path = tmp_path / "poses.csv"
        path.write_text("old content\n")

        def boom(*args, **kwargs):
            raise OSError("disk full")

        monkeypatch.setattr(np, "savetxt", boom)
        with pytest.raises(OSError, match="disk full"):
            write_poses(path, s)
        assert path.read_text() == "old content\n"
        assert sorted(os.listdir(tmp_path)) == ["poses.csv"]

    def test_written_file_has_the_usual_permissions(self, tmp_path):
        t = np.linspace(0.0, 1.0, 11)
        path = tmp_path / "poses.csv"
        write_poses(path, PoseStream(t, _constant_twist_stream(t)))
        mask = os.umask(0)
        os.umask(mask)
        assert os.stat(path).st_mode & 0o777 == 0o666 & ~mask

    def test_bad_arguments(self, tmp_path):
        t = np.linspace(0.0, 1.0, 11)
        s = PoseStream(t, _constant_twist_stream(t))
        with pytest.raises(InvalidInputError, match="expected a PoseStream"):
            write_poses(tmp_path / "x.csv", (t, s.T))
        with pytest.raises(InvalidInputError, match="format"):
            write_poses(tmp_path / "x.csv", s, format="json")
        with pytest.raises(InvalidInputError, match="separator"):
            write_poses(tmp_path / "x.csv", s, separator=";")
