"""Pose files as other tools write them: stamps out of order, repeated stamps, extra columns.

``read_poses`` sorts timestamps a driver's jitter put slightly out of order (with a warning
that counts them) and refuses a file whose timestamps jump back further (two recordings
concatenated, a corrupted row), at the line; it drops repeated timestamps, keeping the
first.  Files with more columns than ``t, x, y, z, qx, qy, qz, qw`` are read when the 8 are
found by name in the header, or chosen with ``columns=``; every way of getting that wrong
has a file here, and the message must name the file, the line and what is missing.
"""
from __future__ import annotations

import warnings

import numpy as np
import pytest

from axxb_cv import geometry as geo
from axxb_cv.errors import InvalidInputError
from axxb_cv.association import PoseFileError, PoseFileWarning, PoseStream, read_poses, write_poses
from axxb_cv.association._io import MAX_DISORDER_PERIODS, order_stamps


def _write(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text)
    return path


def _stream(n=50, period=0.0625, seed=0):
    """A random stream; the period is a binary fraction, so that lags are exact multiples of it."""
    rng = np.random.default_rng(seed)
    t = 100.0 + period * np.arange(n)
    q = rng.normal(size=(n, 4))
    T = geo.make_transform(geo.matrix_from_quat(q / np.linalg.norm(q, axis=1, keepdims=True)),
                           rng.normal(size=(n, 3)))
    return PoseStream(t, T)


def _rows(stream):
    """``t, x, y, z, qx, qy, qz, qw`` rows of a stream, ``(n, 8)``, written exactly with ``%.17g``."""
    q = geo.quat_from_matrix(stream.T[:, :3, :3])
    return np.column_stack([stream.t, stream.positions, q[:, 1:], q[:, :1]])


def _text(rows, sep=","):
    return "".join(sep.join(f"{v:.17g}" for v in r) + "\n" for r in rows)


def _no_warning():
    ctx = warnings.catch_warnings()
    ctx.__enter__()
    warnings.simplefilter("error")
    return ctx


# ----------------------------------------------------------------------------------
# the rule
# ----------------------------------------------------------------------------------
class TestOrderStamps:
    def test_in_order_is_untouched(self):
        so = order_stamps(np.arange(5.0))
        assert so.in_order and so.keep.tolist() == [0, 1, 2, 3, 4] and so.period == 1.0

    def test_sorts_stably_and_measures_the_lag_against_the_running_maximum(self):
        t = np.array([0.0, 1.0, 2.0, 1.5, 3.0, 3.0, 4.0, 2.5])
        so = order_stamps(t)
        assert so.keep.tolist() == [0, 1, 3, 2, 7, 4, 6]
        assert so.late.tolist() == [3, 7] and so.max_lag == pytest.approx(1.5)
        assert so.duplicates.tolist() == [5] and so.duplicate_of.tolist() == [4]
        assert so.period == 0.5
        # 2.5 after 4.0 is 1.5 s back: 3 median periods of 0.5 s, the limit, refused.
        assert so.too_late == 7 and so.lead == 6
        assert order_stamps(t, max_periods=3.01).too_late is None

    def test_a_file_written_backwards_falls_ever_further_behind(self):
        so = order_stamps(np.arange(10.0)[::-1])
        # Each step is one period back, but the lag behind the first stamp grows.
        assert so.too_late == int(MAX_DISORDER_PERIODS) and so.lead == 0

    def test_integer_nanoseconds(self):
        t = np.array([10, 20, 40, 30, 50], dtype=np.int64) * 1_000_000
        so = order_stamps(t)
        assert so.keep.tolist() == [0, 1, 3, 2, 4] and so.late.tolist() == [3]


# ----------------------------------------------------------------------------------
# timestamps out of order, repeated
# ----------------------------------------------------------------------------------
class TestStampOrderInFiles:
    @pytest.mark.parametrize("fmt, sep", [("csv", ","), ("tum", " ")])
    def test_jitter_is_sorted_with_a_warning_counting_it(self, tmp_path, fmt, sep):
        s = _stream()
        rows = _rows(s)
        order = np.arange(len(rows))
        for k in (7, 20, 33):
            order[[k, k + 1]] = order[[k + 1, k]]  # frames stamped out of order by a period
        path = _write(tmp_path, f"jitter.{fmt}", "# a comment\n" + _text(rows[order], sep))
        with pytest.warns(PoseFileWarning, match=r"jitter\.\w+:10: 3 timestamps out of order, behind an earlier one "
                                                 r"by at most 0\.0625 s \(1 median sample periods\), sorted"):
            back = read_poses(path, format=fmt)
        np.testing.assert_array_equal(back.t, s.t)
        np.testing.assert_allclose(back.T, s.T, atol=1e-15)

    def test_a_stamp_just_within_the_limit_is_sorted(self, tmp_path):
        rows = _rows(_stream())
        late = rows[10].copy()
        rows = np.delete(rows, 10, axis=0)
        rows = np.insert(rows, 12, late, axis=0)  # 2 periods late: after the rows of 11 and 12
        with pytest.warns(PoseFileWarning, match=r"1 timestamp out of order, behind an earlier one by at most 0\.125 s"):
            back = read_poses(_write(tmp_path, "late.csv", _text(rows)))
        assert np.all(np.diff(back.t) > 0) and len(back) == 50

    @pytest.mark.parametrize("name, make, line, lead_line", [
        # Two recordings appended: the second's first row is a whole recording back.
        ("concatenated.csv", lambda r: np.concatenate([r, r]), 51, 50),
        # A row from far back (a corrupted stamp, a buffer flushed late).
        ("far_back.csv", lambda r: np.insert(r, 30, r[5], axis=0), 31, 30),
        # Written backwards: each step one period, but 3 periods behind the first by line 4.
        ("reversed.csv", lambda r: r[::-1], 4, 1),
    ])
    def test_a_stamp_three_periods_back_is_refused_at_its_line(self, tmp_path, name, make, line, lead_line):
        rows = make(_rows(_stream()))
        path = _write(tmp_path, name, _text(rows))
        with pytest.raises(PoseFileError) as info:
            read_poses(path)
        err = info.value
        assert err.path == str(path) and err.line == line
        assert f"of line {lead_line}; out-of-order timestamps are sorted when less than 3 periods back" in err.rule
        assert "median sample periods of 0.0625 s" in err.rule and "concatenated or corrupted" in err.rule
        assert str(err).startswith(f"{path}:{line}: timestamp ")

    def test_repeated_stamps_are_dropped_keeping_the_first(self, tmp_path):
        s = _stream()
        rows = _rows(s)
        same = rows[10]                                  # the same line twice
        other = rows[20].copy()
        other[1:4] += 1.0                                # another pose at a stamp already seen
        rows = np.insert(rows, [11, 21], [same, other], axis=0)
        with pytest.warns(PoseFileWarning, match=r"repeated\.csv:12: 2 repeated timestamps dropped \(1 of them with a "
                                                 r"pose different from that of the first, which is kept\)"):
            back = read_poses(_write(tmp_path, "repeated.csv", _text(rows)))
        np.testing.assert_array_equal(back.t, s.t)
        np.testing.assert_allclose(back.T, s.T, atol=1e-15)

    def test_a_repeated_line_with_the_same_pose_says_so(self, tmp_path):
        rows = _rows(_stream())
        rows = np.insert(rows, 5, rows[4], axis=0)
        with pytest.warns(PoseFileWarning, match=r"1 repeated timestamp dropped \(each with the same pose as the "
                                                 r"first\)"):
            assert len(read_poses(_write(tmp_path, "twice.csv", _text(rows)))) == 50

    def test_nothing_left_but_one_stamp(self, tmp_path):
        path = _write(tmp_path, "one.csv", "1.0,0,0,0,0,0,0,1\n1.0,0,0,0,0,0,0,1\n1.0,1,0,0,0,0,0,1\n")
        with pytest.raises(PoseFileError, match=r"one.csv:2: timestamp 1.0 equals the previous one 1.0 \(line 1\); "
                                                r"without repeated timestamps 1 pose is left"):
            read_poses(path)

    def test_files_in_order_give_no_warning(self, tmp_path):
        s = _stream()
        path = tmp_path / "ok.csv"
        write_poses(path, s)
        ctx = _no_warning()
        try:
            back = read_poses(path)
        finally:
            ctx.__exit__(None, None, None)
        np.testing.assert_array_equal(back.t, s.t)


# ----------------------------------------------------------------------------------
# more columns than 8
# ----------------------------------------------------------------------------------
#: An export of another tool: an index, joint angles, the estimate, the ground truth, a flag.
WIDE_NAMES = (["frame", "time"] + [f"joint_{k}" for k in range(1, 7)]
              + ["pos_x", "pos_y", "pos_z", "quat_x", "quat_y", "quat_z", "quat_w"]
              + ["gt_px", "gt_py", "gt_pz", "gt_qx", "gt_qy", "gt_qz", "gt_qw", "status", "note [-]", "score (0-1)",
                 "valid", "temperature"])
ESTIMATE = ("time", "pos_x", "pos_y", "pos_z", "quat_x", "quat_y", "quat_z", "quat_w")
TRUTH = ("time", "gt_px", "gt_py", "gt_pz", "gt_qx", "gt_qy", "gt_qz", "gt_qw")


def _wide_file(tmp_path, name="export.csv", names=WIDE_NAMES, drop_field_at=None, sep=","):
    est, truth = _stream(20, seed=1), _stream(20, seed=2)
    e, g = _rows(est), _rows(truth)
    lines = [sep.join(names)]
    for k in range(len(e)):
        fields = ([str(k), f"{e[k, 0]:.17g}"] + [f"{0.1 * k + j:.3f}" for j in range(6)]
                  + [f"{v:.17g}" for v in e[k, 1:]] + [f"{v:.17g}" for v in g[k, 1:]]
                  + ["TRACKING" if k % 3 else "LOST", "", f"{0.5:.2f}", "true", "21.5"])
        if drop_field_at == k:
            fields.pop(9)
        lines.append(sep.join(fields))
    assert len(lines[0].split(sep)) == 27
    return _write(tmp_path, name, "\n".join(lines) + "\n"), est, truth


class TestColumns:
    def test_a_wide_header_with_recognised_names_is_read(self, tmp_path):
        path, est, _ = _wide_file(tmp_path)
        back = read_poses(path)  # time, pos_*, quat_* are aliases; the rest (text too) is ignored
        np.testing.assert_array_equal(back.t, est.t)
        np.testing.assert_allclose(back.T, est.T, atol=1e-15)

    @pytest.mark.parametrize("columns", [
        list(TRUTH),
        ",".join(TRUTH),                                 # the command line's spelling
        [1, 15, 16, 17, 18, 19, 20, 21],                 # 0-based numbers
        "1,15,16,17,18,19,20,21",
        ["time", 15, 16, 17, "GT_QX", "gt_qy", "gt_qz", "gt_qw"],  # mixed; names without case
    ])
    def test_columns_choose_another_set(self, tmp_path, columns):
        path, _, truth = _wide_file(tmp_path)
        back = read_poses(path, columns=columns)
        np.testing.assert_array_equal(back.t, truth.t)
        np.testing.assert_allclose(back.T, truth.T, atol=1e-15)

    def test_columns_of_a_file_without_header(self, tmp_path):
        path, est, _ = _wide_file(tmp_path)
        body = path.read_text().split("\n", 1)[1]
        # Whitespace-separated too, without the text columns (TUM-like files with extra columns).
        plain = _write(tmp_path, "plain.csv", body)
        back = read_poses(plain, columns=list(range(1, 2)) + list(range(8, 15)))
        np.testing.assert_allclose(back.T, est.T, atol=1e-15)
        spaced = _write(tmp_path, "spaced.txt", "".join(" ".join(f for f in ln.split(",")[:15]) + "\n"
                                                        for ln in body.splitlines()))
        back = read_poses(spaced, format="tum", columns="1,8,9,10,11,12,13,14")
        np.testing.assert_allclose(back.T, est.T, atol=1e-15)

    def test_names_in_units_and_case_are_found(self, tmp_path):
        names = ["Time [s]", "X (m)", "Y (m)", "Z (m)", "QX", "QY", "QZ", "QW", "speed"]
        text = ",".join(names) + "\n1.0,0.1,0.2,0.3,0,0,0,1,5\n2.0,0.2,0.3,0.4,0,0,0.6,0.8,6\n"
        back = read_poses(_write(tmp_path, "units.csv", text))
        np.testing.assert_allclose(back.positions, [[0.1, 0.2, 0.3], [0.2, 0.3, 0.4]])
        back = read_poses(_write(tmp_path, "units.csv", text), columns="time [s],x (m),Y (m),z,qx,qy,qz,qw")
        np.testing.assert_array_equal(back.t, [1.0, 2.0])

    def test_an_eight_name_header_can_be_overridden(self, tmp_path):
        text = "a,b,c,d,e,f,g,h\n1.0,0,0,0,0.1,0.2,0.3,1\n2.0,0,0,0,0.2,0.3,0.4,1\n"
        back = read_poses(_write(tmp_path, "abc.csv", text), columns="a,e,f,g,b,c,d,h")
        np.testing.assert_allclose(back.positions, [[0.1, 0.2, 0.3], [0.2, 0.3, 0.4]])


class TestColumnErrors:
    def _raises(self, path, line, fragments, **kwargs):
        with pytest.raises(PoseFileError) as info:
            read_poses(path, **kwargs)
        err = info.value
        assert err.path == str(path) and err.line == line, (err.line, str(err))
        for f in fragments:
            assert f in err.rule, (f, err.rule)
        assert str(err).startswith(f"{path}:{line}: " if line else f"{path}: ")
        return err

    def test_a_wide_header_without_one_of_the_columns_names_the_nearest(self, tmp_path):
        names = [n if n != "quat_w" else "quat_ww" for n in WIDE_NAMES]
        path, _, _ = _wide_file(tmp_path, names=names)
        self._raises(path, 1, ["the header has 27 names; expected 8 (t, x, y, z, qx, qy, qz, qw), or more among "
                               "which each of them is found by name once: no column for qw (nearest: 'quat_ww', 'gt_qw')",
                               "pass columns (8 header names or 0-based column numbers, in the order t, x, y, z"])

    def test_a_column_found_twice_is_ambiguous(self, tmp_path):
        names = [n if n != "gt_px" else "x" for n in WIDE_NAMES]
        path, _, _ = _wide_file(tmp_path, names=names)
        self._raises(path, 1, ["x in columns 'pos_x', 'x'"])

    def test_a_named_column_not_in_the_header(self, tmp_path):
        path, _, _ = _wide_file(tmp_path)
        cols = list(TRUTH)
        cols[4] = "gt_q_x"
        err = self._raises(path, 1, ["columns names 'gt_q_x' (qx), but the header has no such column; nearest: "
                                     "'gt_qx'"], columns=cols)
        assert isinstance(err, InvalidInputError)
        cols[4] = "orientation"
        self._raises(path, 1, ["its names are frame, time, joint_1"], columns=cols)

    def test_names_need_a_header(self, tmp_path):
        path, _, _ = _wide_file(tmp_path)
        plain = _write(tmp_path, "plain.csv", path.read_text().split("\n", 1)[1])
        self._raises(plain, 1, ["columns names 'time' (t), but the file has no header line"], columns=list(ESTIMATE))

    def test_a_column_number_beyond_the_last(self, tmp_path):
        path, _, _ = _wide_file(tmp_path)
        self._raises(path, 1, ["columns[7] (qw) is column 27, but the header has 27 columns (0 to 26)"],
                     columns=[1, 8, 9, 10, 11, 12, 13, 27])

    def test_one_column_for_two(self, tmp_path):
        path, _, _ = _wide_file(tmp_path)
        self._raises(path, 1, ["columns selects column 8 ('pos_x') for both x and y"],
                     columns=[1, 8, 8, 10, 11, 12, 13, 14])

    def test_a_line_that_lost_a_field(self, tmp_path):
        path, _, _ = _wide_file(tmp_path, drop_field_at=6)
        self._raises(path, 8, ["expected 27 comma-separated fields, as many as the header has names, got 26"])

    def test_text_in_a_chosen_column(self, tmp_path):
        path, _, _ = _wide_file(tmp_path)
        self._raises(path, 2, ["field 23 (qw) is 'LOST', not a number"], columns="time,8,9,10,11,12,13,status")

    def test_a_wide_headerless_file_suggests_columns(self, tmp_path):
        path, _, _ = _wide_file(tmp_path)
        plain = _write(tmp_path, "plain.csv", path.read_text().split("\n", 1)[1])
        self._raises(plain, 1, ["expected 8 comma-separated numbers (t, x, y, z, qx, qy, qz, qw), got 27 (to read 8 "
                                "of its columns, pass columns"])

    def test_a_short_header_still_says_so(self, tmp_path):
        self._raises(_write(tmp_path, "h7.csv", "t,x,y,z,qx,qy,qz\n1,0,0,0,0,0,0\n"), 1,
                     ["the header has 7 names; expected 8"])

    @pytest.mark.parametrize("columns, match", [
        (["t", "x"], "columns has 2 entries; expected 8 header names or 0-based column numbers"),
        ("t,x,y,z,qx,qy,qz,qw,extra", "columns has 9 entries"),
        ([0, 1, 2, 3, 4, 5, 6, -7], "columns\\[7\\] is -7; column numbers start at 0"),
        ([0, 1, 2, 3, 4, 5, 6, True], "columns\\[7\\] is True"),
        ([0, 1, 2, 3, 4, 5, 6, 7.0], "columns\\[7\\] is 7.0"),
        ("t,x,,z,qx,qy,qz,qw", "columns\\[2\\] is ''"),
        (8, "columns=8; expected 8 header names"),
    ])
    def test_bad_columns_arguments(self, tmp_path, columns, match):
        path = _write(tmp_path, "p.csv", "1,0,0,0,0,0,0,1\n2,0,0,0,0,0,0,1\n")
        with pytest.raises(InvalidInputError, match=match) as info:
            read_poses(path, columns=columns)
        assert not isinstance(info.value, PoseFileError)
