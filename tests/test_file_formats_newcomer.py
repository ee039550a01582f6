"""Pose files as other tools write them: time units, field separators, quaternion order.

What a user sees who gives ``axxb-realign`` (and :func:`axxb_cv.association.read_poses`)
files that are right but not in the layout the project writes:

- stamps in milliseconds, microseconds or nanoseconds (told by the rate and by the size of
  epoch stamps) are converted, with one warning that names the unit, the factor and the
  ``--time-scale`` that sets it; an explicit ``--time-scale`` is used without a word; stamps
  whose unit cannot be told are bad input (exit 2) naming the flag to add;
- the time offset's warning about the edge of its search range names the offset printed;
- semicolon-, tab- and whitespace-separated files (and decimal commas where the separator
  allows them) read like comma-separated ones; other separators are refused by name;
- a file with its quaternions scalar-first gives a loud warning naming the ``--columns``
  value that reads it.

Each file is written from a seeded session of :func:`axxb_cv.synthetic.simulate_streams`,
so X can be compared with the simulation's truth; files in the project's own layout give
none of these warnings.
"""
from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

from axxb_cv import geometry as geo
from axxb_cv.association import PoseFileError, PoseFileWarning, PoseStream, _cli as cli, estimate_time_offset, read_poses
from axxb_cv.association._io import TIME_UNITS, TimeUnitWarning, column_order, guess_time_unit
from axxb_cv.errors import HandEyeWarning
from axxb_cv.synthetic import simulate_streams

ORIGIN = 1_718_000_000.0  # 2024-06-10, as real logs carry epoch times
DELTA = 0.8
SCALAR_FIRST = "0,1,2,3,5,6,7,4"
# Distance of X from the simulation's truth, on this session read right: measured 0.014 deg
# and 0.18 mm (pose noise 0.1 deg, 0.5 mm per axis).
X_DEG, X_LENGTH = 0.1, 1e-3


@pytest.fixture(scope="module")
def session():
    """30 s of a hand at 100 Hz and an eye at 30 Hz, epoch seconds, with the truth."""
    return simulate_streams(30.0, delta=DELTA, hand_time_origin=ORIGIN, random_state=20240611)


def _write(path, stream, *, factor=1.0, origin=0.0, sep=",", header=True, scalar_first=False,
           decimal_comma=False, junk_column=False):
    """``stream`` as a pose file: stamps ``(t - origin) * factor``, fields joined by ``sep``."""
    q = geo.quat_from_matrix(stream.T[:, :3, :3])  # (w, x, y, z)
    quat = q if scalar_first else np.column_stack([q[:, 1:], q[:, :1]])
    t = (stream.t - origin) * factor
    columns = [t[:, None], stream.positions, quat]
    names = ["t", "x", "y", "z"] + (["qw", "qx", "qy", "qz"] if scalar_first else ["qx", "qy", "qz", "qw"])
    if junk_column:
        columns.insert(1, np.arange(len(t))[:, None] % 7)
        names.insert(1, "flag")
    rows = np.hstack(columns)
    lines = [sep.join(names)] if header else []
    for row in rows:
        text = sep.join(f"{v:.17g}" for v in row)
        lines.append(text.replace(".", ",") if decimal_comma else text)
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def _run(capsys, tmp_path, hand, eye, *flags):
    """``axxb-realign HAND EYE FLAGS --json``: (exit code, stdout, stderr, the JSON or None)."""
    out = tmp_path / "result.json"
    out.unlink(missing_ok=True)  # a run that fails writes none: none from an earlier run either
    code = cli.main([str(hand), str(eye), *map(str, flags), "--json", str(out), "--no-progress"])
    captured = capsys.readouterr()
    result = json.loads(out.read_text(encoding="utf-8")) if out.exists() else None
    return code, captured.out, captured.err, result


def _assert_x_is_the_truth(result, truth):
    X = np.array(result["X"])
    assert geo.rotation_distance_deg(X[:3, :3], truth.X[:3, :3]) < X_DEG
    assert np.linalg.norm(X[:3, 3] - truth.X[:3, 3]) < X_LENGTH
    assert abs(result["time_offset_s"] - DELTA) < 2e-3


@pytest.fixture(scope="module")
def seconds_run(session, tmp_path_factory):
    """The session in the project's layout (epoch seconds, commas): the reference run."""
    hand, eye, _ = session
    folder = tmp_path_factory.mktemp("seconds")
    h, e = _write(folder / "hand.csv", hand), _write(folder / "eye.csv", eye)
    out = folder / "result.json"
    assert cli.main([str(h), str(e), "--json", str(out), "--no-progress"]) == 0
    return json.loads(out.read_text(encoding="utf-8"))


def test_files_in_the_projects_layout_get_no_warning(seconds_run, session):
    assert seconds_run["warnings"] == []
    assert seconds_run["inputs"]["hand"]["time_scale"] == seconds_run["inputs"]["eye"]["time_scale"] == 1.0
    assert seconds_run["crosscheck"]["agree"] is True
    _assert_x_is_the_truth(seconds_run, session[2])


# ----------------------------------------------------------------------------------
# time units
# ----------------------------------------------------------------------------------
class TestTimeUnits:
    def test_epoch_milliseconds_in_both_files_are_converted_with_one_warning(self, capsys, tmp_path, session,
                                                                           seconds_run):
        hand, eye, truth = session
        h = _write(tmp_path / "hand_ms.csv", hand, factor=1e3)
        e = _write(tmp_path / "eye_ms.csv", eye, factor=1e3)
        code, out, err, result = _run(capsys, tmp_path, h, e)
        assert code == 0, err
        (warning,) = result["warnings"]  # one, for both files
        assert "timestamps of both files are in milliseconds" in warning and "epoch time in milliseconds" in warning
        assert "(times 0.001)" in warning and warning.endswith("add --time-scale 0.001")
        assert [ln for ln in out.splitlines() if ln.startswith("warning:")] == [f"warning: {warning}"]
        assert "WARNING" not in err and "edge of the search range" not in out + err
        assert result["inputs"]["hand"]["time_scale"] == result["inputs"]["eye"]["time_scale"] == 1e-3
        assert result["crosscheck"]["agree"] is True
        _assert_x_is_the_truth(result, truth)
        np.testing.assert_allclose(result["X"], seconds_run["X"], atol=1e-6)

    @pytest.mark.parametrize("factor, unit, origin", [
        (1e6, "microseconds", 0.0),           # epoch microseconds
        (1e9, "nanoseconds", 0.0),            # epoch nanoseconds (a camera driver's)
        (1e3, "milliseconds", ORIGIN - 5.0),  # milliseconds since a start: the rate alone tells
    ], ids=["epoch_us", "epoch_ns", "relative_ms"])
    def test_other_units_are_told_by_their_size_or_their_rate(self, capsys, tmp_path, session, factor, unit,
                                                              origin):
        hand, eye, truth = session
        h = _write(tmp_path / "hand.csv", hand, factor=factor, origin=origin)
        e = _write(tmp_path / "eye.csv", eye, factor=factor, origin=origin)
        code, _, err, result = _run(capsys, tmp_path, h, e)
        assert code == 0, err
        (warning,) = result["warnings"]
        assert f"are in {unit}, not seconds" in warning
        assert ("Unix epoch time" in warning) == (origin == 0.0)  # else the rate: "... Hz in {unit}"
        assert f"Hz in {unit}" in warning
        scale = 1.0 / factor
        assert warning.endswith(f"add --time-scale {scale:g}".replace("e-0", "e-"))
        _assert_x_is_the_truth(result, truth)

    def test_one_file_in_nanoseconds_names_its_own_flag(self, capsys, tmp_path, session):
        hand, eye, truth = session
        h = _write(tmp_path / "hand.csv", hand)
        e = _write(tmp_path / "eye_ns.csv", eye, factor=1e9)
        code, _, err, result = _run(capsys, tmp_path, h, e)
        assert code == 0, err
        (warning,) = result["warnings"]
        assert "eye_ns.csv: the timestamps are in nanoseconds, not seconds" in warning
        assert warning.endswith("pass --eye-time-scale 1e-9") and "--hand-time-scale" not in warning
        assert result["inputs"]["eye"]["time_scale"] == 1e-9 and result["inputs"]["hand"]["time_scale"] == 1.0
        _assert_x_is_the_truth(result, truth)

    def test_an_explicit_time_scale_wins_without_a_warning(self, capsys, tmp_path, session, seconds_run):
        hand, eye, _ = session
        h = _write(tmp_path / "hand_ms.csv", hand, factor=1e3)
        e = _write(tmp_path / "eye_ms.csv", eye, factor=1e3)
        code, _, err, result = _run(capsys, tmp_path, h, e, "--time-scale", "0.001")
        assert code == 0, err
        assert result["warnings"] == [] and err == ""
        np.testing.assert_allclose(result["X"], seconds_run["X"], atol=1e-6)

    def test_stamps_whose_unit_cannot_be_told_exit_2_naming_the_flag(self, capsys, tmp_path):
        # A 2 kHz tracker logging milliseconds since its start: a spacing of 0.5 is also a
        # stream at 2 Hz in seconds, and nothing says which.
        hand, eye, _ = simulate_streams(8.0, hand_rate=2000.0, delta=0.2, hand_time_origin=100.0, random_state=5)
        h = _write(tmp_path / "hand.csv", hand, factor=1e3)
        e = _write(tmp_path / "eye.csv", eye, factor=1e3)
        code, out, err, result = _run(capsys, tmp_path, h, e)
        assert code == 2 and result is None and out == ""
        (line,) = [ln for ln in err.splitlines() if ln.startswith("axxb-realign: error: ")]
        assert f"the time unit of {h} cannot be told from its timestamps" in line
        assert "2000 Hz in milliseconds" in line and "2 Hz in seconds" in line
        # The eye file's unit, milliseconds, comes first.
        assert line.endswith(f"add --hand-time-scale 0.001 (milliseconds, as {e}) or --hand-time-scale 1 (seconds)")
        code, _, err, result = _run(capsys, tmp_path, h, e, "--hand-time-scale", "0.001")
        assert code == 0, err
        assert not any("cannot be told" in w for w in result["warnings"])

    def test_the_search_range_warning_names_the_offset_it_returns(self, session):
        # Milliseconds read as seconds (the unit given wrongly): 0.1 Hz streams, a coarse
        # grid of a few points, a refined offset beyond the range.
        hand, eye, _ = session
        slow = [PoseStream(s.t * 1e3, s.T, name=s.name) for s in (hand, eye)]
        to = estimate_time_offset(*slow)
        (edge,) = [w for w in to.warnings if w.kind == "range_edge"]
        assert f"the best offset {to.delta:+.3f} s lies" in edge
        assert "are the timestamps in seconds?" in edge
        # Right streams: the offset is well inside the range, nothing to say.
        right = estimate_time_offset(hand, eye)
        assert abs(right.delta - DELTA) < 2e-3
        assert not [w for w in right.warnings if w.kind == "range_edge"]


class TestReadPosesTimeUnit:
    def test_epoch_milliseconds_are_converted_with_a_warning_of_the_projects_class(self, tmp_path, session):
        hand = session[0]
        path = _write(tmp_path / "hand_ms.csv", hand, factor=1e3)
        with pytest.warns(TimeUnitWarning) as record:
            s = read_poses(path)
        (w,) = record
        assert isinstance(w.message, HandEyeWarning) and isinstance(w.message, PoseFileWarning)
        assert w.message.guess.time_scale == 1e-3 and w.message.guess.unit == "milliseconds"
        assert str(w.message).endswith("pass time_scale=0.001")
        np.testing.assert_allclose(s.t, hand.t, rtol=0, atol=1e-6)

    def test_seconds_and_an_explicit_scale_read_without_a_warning(self, tmp_path, session):
        hand = session[0]
        seconds = _write(tmp_path / "hand.csv", hand)
        ms = _write(tmp_path / "hand_ms.csv", hand, factor=1e3)
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            a = read_poses(seconds)
            b = read_poses(ms, time_scale=1e-3)
        np.testing.assert_array_equal(a.t, hand.t)
        np.testing.assert_allclose(b.t, hand.t, rtol=0, atol=1e-6)

    def test_few_epoch_millisecond_stamps_are_milliseconds(self, tmp_path):
        # Too few stamps to show a rate: the size alone (1.7e12 is epoch milliseconds).
        path = tmp_path / "few.csv"
        path.write_text("1718000000000,0,0,0,0,0,0,1\n1718000000010,0.1,0,0,0,0,0,1\n", encoding="utf-8")
        with pytest.warns(TimeUnitWarning, match=r"milliseconds.*pass time_scale=0\.001$"):
            s = read_poses(path)
        np.testing.assert_allclose(s.t, [1_718_000_000.0, 1_718_000_000.01])

    @pytest.mark.parametrize("stamp, unit, scale", [
        (1_718_000_000_000, "milliseconds", "0.001"), (1_718_000_000_000_000, "microseconds", "1e-6"),
        (1_718_000_000_000_000_000, "nanoseconds", "1e-9"),
    ])
    def test_seconds_given_for_epoch_stamps_of_another_unit_name_that_unit(self, tmp_path, stamp, unit, scale):
        path = tmp_path / "given.csv"
        step = round(0.01 / float(scale))  # 10 ms, representable at these sizes
        path.write_text(f"{stamp - step},0,0,0,0,0,0,1\n{stamp},0.1,0,0,0,0,0,1\n", encoding="utf-8")
        with pytest.warns(PoseFileWarning) as record:
            read_poses(path, time_scale=1.0)
        (w,) = record
        assert not isinstance(w.message, TimeUnitWarning)  # the unit given is kept
        assert "beyond 30,000 years" in str(w.message)
        assert str(w.message).endswith(f"if they are {unit}, pass time_scale={scale}")
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            s = read_poses(path, time_scale=float(scale))  # the unit named: nothing to say
        assert s.t[1] == pytest.approx(1_718_000_000.0)

    @pytest.mark.parametrize("first, spacing, expected", [
        (1.718e9, 0.01, 1.0),        # epoch seconds at 100 Hz
        (1.718e9, 1.0, 1.0),         # epoch seconds at 1 Hz: the size settles it
        (1.718e12, 1.0, 1e-3),       # epoch milliseconds at 1 kHz
        (1.718e15, 1e4, 1e-6),       # epoch microseconds at 100 Hz
        (1.718e18, 3.3e7, 1e-9),     # epoch nanoseconds at 30 Hz
        (0.0, 1 / 30, 1.0),          # seconds since the start at 30 Hz
        (0.0, 10.0, 1e-3),           # milliseconds since the start at 100 Hz
        (0.0, 1.0, 1e-3),            # milliseconds since the start at 1 kHz
        (3.6e12, 1e7, 1e-9),         # nanoseconds since boot, an hour in: not epoch milliseconds
        (0.0, 2e6, 1e-9),            # nanoseconds at 500 Hz
        (0.0, 0.5, None),            # 2 Hz in seconds or 2 kHz in milliseconds
        (0.0, 2e3, 1e-6),            # microseconds at 500 Hz
        (0.0, 500.0, None),          # 2 kHz in microseconds or 2 Hz in milliseconds
    ])
    def test_the_unit_a_time_column_gives_away(self, first, spacing, expected):
        rng = np.random.default_rng(7)
        t = first + spacing * (np.arange(200) + rng.uniform(-0.05, 0.05, 200))
        g = guess_time_unit(t)
        assert g.time_scale == expected
        if expected is None:
            assert g.ambiguous and len(g.candidates) == 2 and set(g.candidates) <= set(TIME_UNITS)
        else:
            assert g.candidates == (expected,) and not g.ambiguous


# ----------------------------------------------------------------------------------
# field separators
# ----------------------------------------------------------------------------------
class TestSeparators:
    @pytest.mark.parametrize("sep, decimal_comma, header", [
        (";", False, True), ("\t", False, True), (" ", False, True), (";", True, True), ("\t", True, False),
        ("; ", False, False),
    ], ids=["semicolon", "tab", "space_with_header", "semicolon_decimal_comma", "tab_decimal_comma",
            "semicolon_space"])
    def test_other_separators_read_like_commas(self, tmp_path, session, sep, decimal_comma, header):
        eye = session[1]
        reference = read_poses(_write(tmp_path / "eye.csv", eye))
        path = _write(tmp_path / "eye_other.csv", eye, sep=sep, decimal_comma=decimal_comma, header=header)
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            s = read_poses(path)
        np.testing.assert_array_equal(s.t, reference.t)
        np.testing.assert_array_equal(s.T, reference.T)

    def test_semicolon_and_tab_files_on_the_command_line(self, capsys, tmp_path, session, seconds_run):
        hand, eye, truth = session
        h = _write(tmp_path / "hand.csv", hand, sep=";")
        e = _write(tmp_path / "eye.tsv", eye, sep="\t")
        code, _, err, result = _run(capsys, tmp_path, h, e)
        assert code == 0, err
        assert result["warnings"] == []
        np.testing.assert_allclose(result["X"], seconds_run["X"], atol=1e-12)
        _assert_x_is_the_truth(result, truth)

    def test_an_unknown_separator_is_named(self, tmp_path, session):
        path = _write(tmp_path / "eye.csv", session[1], sep="|")
        with pytest.raises(PoseFileError) as info:
            read_poses(path)
        assert info.value.line == 1
        assert info.value.rule == ("the fields seem to be separated by '|' (7 in the line); accepted separators "
                                   "are comma, semicolon, tab and whitespace")

    def test_decimal_commas_between_commas_are_refused_with_the_reason(self, tmp_path, session):
        path = _write(tmp_path / "eye.csv", session[1], decimal_comma=True, header=False)
        with pytest.raises(PoseFileError) as info:
            read_poses(path)
        assert info.value.line == 1
        assert "expected 8 comma-separated numbers" in info.value.rule and "got 16" in info.value.rule
        assert "decimal commas" in info.value.rule and "semicolons" in info.value.rule

    def test_a_csv_file_read_as_tum_says_so(self, tmp_path, session):
        path = _write(tmp_path / "eye.csv", session[1], sep=";")
        with pytest.raises(PoseFileError) as info:
            read_poses(path, format="tum")
        assert "the TUM format has no header" in info.value.rule
        assert "semicolon-separated: a CSV file? pass format='csv'" in info.value.rule


# ----------------------------------------------------------------------------------
# quaternion order
# ----------------------------------------------------------------------------------
def _quaternion_warnings(out, err):
    return [ln for ln in (out + err).splitlines() if "scalar-first" in ln]


class TestQuaternionOrder:
    def test_a_scalar_first_eye_file_names_the_columns_to_pass(self, capsys, tmp_path, session, seconds_run):
        hand, eye, truth = session
        h = _write(tmp_path / "hand.csv", hand)
        e = _write(tmp_path / "eye.csv", eye, header=False, scalar_first=True)
        code, out, err, result = _run(capsys, tmp_path, h, e)
        assert code == 0
        (line,) = _quaternion_warnings(out, err)
        assert line.startswith(f"WARNING: the quaternions of EYE ({e}) are probably scalar-first")
        assert line.endswith(f"add --eye-columns {SCALAR_FIRST}") and "the cross-check agrees" in line
        assert sum(SCALAR_FIRST in w for w in result["warnings"]) == 1
        # --strict refuses the disagreement, and still says why.
        code, out, err, result = _run(capsys, tmp_path, h, e, "--strict")
        assert code == 1 and result is None
        assert [ln for ln in err.splitlines() if "scalar-first" in ln] == [line]
        # The value given is the fix: the same X as the file in the project's layout.
        code, out, err, result = _run(capsys, tmp_path, h, e, "--eye-columns", SCALAR_FIRST)
        assert code == 0, err
        assert _quaternion_warnings(out, err) == [] and result["warnings"] == []
        np.testing.assert_allclose(result["X"], seconds_run["X"], atol=1e-9)
        _assert_x_is_the_truth(result, truth)

    def test_two_scalar_first_files_need_one_flag(self, capsys, tmp_path, session):
        hand, eye, _ = session
        h = _write(tmp_path / "hand.csv", hand, header=False, scalar_first=True)
        e = _write(tmp_path / "eye.csv", eye, header=False, scalar_first=True)
        code, out, err, _ = _run(capsys, tmp_path, h, e)
        assert code == 0
        (line,) = _quaternion_warnings(out, err)
        assert f"HAND ({h}) and EYE ({e})" in line and line.endswith(f"add --columns {SCALAR_FIRST}")

    def test_the_columns_given_are_re_ordered(self, capsys, tmp_path, session):
        # A column of flags after the time: the user's --eye-columns skips it, and the fix
        # keeps that choice.
        hand, eye, _ = session
        h = _write(tmp_path / "hand.csv", hand)
        e = _write(tmp_path / "eye.csv", eye, header=False, scalar_first=True, junk_column=True)
        assert column_order(e, columns="0,2,3,4,5,6,7,8") == (0, 2, 3, 4, 5, 6, 7, 8)
        code, out, err, _ = _run(capsys, tmp_path, h, e, "--eye-columns", "0,2,3,4,5,6,7,8")
        assert code == 0
        (line,) = _quaternion_warnings(out, err)
        assert line.endswith("add --eye-columns 0,2,3,4,6,7,8,5")

    def test_a_wrong_eye_convention_is_not_taken_for_a_quaternion_order(self, capsys, tmp_path, session):
        hand, eye, _ = session
        h = _write(tmp_path / "hand.csv", hand)
        e = _write(tmp_path / "eye.csv", eye)
        code, out, err, result = _run(capsys, tmp_path, h, e, "--eye-convention", "cam2target")
        assert code == 0 and result["crosscheck"]["agree"] is False
        assert _quaternion_warnings(out, err) == []
        assert "--eye-convention target2cam" in err
