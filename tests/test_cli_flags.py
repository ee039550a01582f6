"""The command lines speak in flags, per-file time scales, plot formats, one exit-code rule, swapped files.

Mostly run as subprocesses, as a user runs ``axxb-realign`` and ``python -m axxb_cv``:

- messages that reach a command-line user name flags (``--eye-convention target2cam``),
  never the library's keywords (``eye_convention='target2cam'``), while the library keeps
  its own spelling; both come from one table, :data:`axxb_cv.association.options.FLAGS`;
- ``--hand-time-scale`` / ``--eye-time-scale`` (``--time-scale`` for both), and the hint
  naming the one to add when a file's stamps or rate look like another unit;
- ``--plot`` writes the format its extension names, refuses others with exit 2;
- both commands: 2 for bad input, 1 for a failed calibration;
- the default method and why (``--help``);
- files given in the wrong order: a WARNING line, in the JSON too;
- ``--clock-drift``: the clock model in the summary and the JSON, and without it the warning
  that names it when the clocks drift.
"""
from __future__ import annotations

import inspect
import json
import os
import pickle
import re
import subprocess
import tempfile
import sys
from pathlib import Path

import numpy as np
import pytest

from axxb_cv import geometry as geo
from axxb_cv.association import _cli as cli, estimate_time_offset, read_poses, realign
from axxb_cv.association._checks import PLAUSIBLE_RATE_HZ, stream_warnings
from axxb_cv.association.options import FLAGS, STREAM_FLAGS, HintedText, cli_text, hint, hinted, library_only
from axxb_cv.synthetic import simulate_streams
from axxb_cv.errors import InvalidInputError

from axxb_datasets import dataset_path, require

REPO = Path(__file__).resolve().parents[1]
# Where the commands run: `python -m` puts its working folder first on sys.path, and the
# checkout's axxb_cv/ would shadow the installed package.
OUTSIDE = Path(tempfile.gettempdir())
SAMPLE = REPO / "sample_data"
HAND = SAMPLE / "hand_stream.csv"
EYE = SAMPLE / "eye_stream.csv"
RECORDING = SAMPLE / "eye_in_hand.json"
# What the sample streams are (sample_data/STREAMS.md): the offset and the summary's rates.
SAMPLE_DELTA = 1.234
# Library spellings of the options of FLAGS: "name=" right after a non-word character.
LIBRARY_SPELLING = re.compile(r"(?<![\w-])(" + "|".join(n for n, f in FLAGS.items() if f.startswith("--")) + r")=")


def _env():
    # The installed package, as a user runs it: nothing from the checkout on sys.path.
    return {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}


def run(*args, module="axxb_cv.association"):
    """``python -m MODULE ARGS`` -> CompletedProcess (text, captured)."""
    return subprocess.run([sys.executable, "-m", module, *map(str, args)], capture_output=True, text=True,
                          env=_env(), cwd=OUTSIDE, timeout=300)


def _library_spellings(*texts):
    return [m.group(0) for t in texts for m in LIBRARY_SPELLING.finditer(t)]


def _rewrite_times(src: Path, dst: Path, convert):
    """``src`` with each data line's time replaced by ``convert(t)`` (a string)."""
    out = []
    for line in src.read_text(encoding="utf-8").splitlines():
        fields = line.split(",")
        if line.startswith("#") or not fields[0][:1].isdigit():
            out.append(line)
        else:
            out.append(",".join([convert(float(fields[0]))] + fields[1:]))
    dst.write_text("\n".join(out) + "\n", encoding="utf-8")
    return dst


def _epoch_ns(t):
    return f"{round(t * 1e6)}000"  # exact integer nanoseconds from microsecond stamps


@pytest.fixture(scope="module")
def eye_ns(tmp_path_factory):
    """EYE with its stamps in Unix epoch nanoseconds (a camera driver's), HAND stays in seconds."""
    return _rewrite_times(EYE, tmp_path_factory.mktemp("ns") / "eye_ns.csv", _epoch_ns)


@pytest.fixture(scope="module")
def sample_json(tmp_path_factory):
    out = tmp_path_factory.mktemp("ref") / "r.json"
    proc = run(HAND, EYE, "--json", out)
    assert proc.returncode == 0, proc.stderr
    return json.loads(out.read_text(encoding="utf-8"))


# ----------------------------------------------------------------------------------
# one table of flags
# ----------------------------------------------------------------------------------
class TestOneTable:
    def test_every_flag_of_the_table_is_a_flag_of_the_parser(self):
        parser = cli.build_parser()
        strings = {s for a in parser._actions for s in a.option_strings}
        metavars = {a.metavar for a in parser._actions if not a.option_strings}
        for name, flag in list(FLAGS.items()) + list(STREAM_FLAGS.items()):
            assert flag in (strings if flag.startswith("--") else metavars), (name, flag)

    def test_every_keyword_of_the_table_is_a_keyword_of_the_library(self):
        keywords = set()
        for f in (realign, read_poses, estimate_time_offset):
            keywords |= set(inspect.signature(f).parameters)
        assert set(FLAGS) <= keywords
        assert {name for name, _ in STREAM_FLAGS} <= keywords

    def test_a_message_renders_both_ways_and_stays_a_str(self):
        m = hinted("try ", hint("eye_convention", "cam2target"), " or raise ", hint("max_offset"),
                   library_only(" (min_overlap)"), "; read it with ", hint("time_scale", 1e-9, stream="eye"))
        assert isinstance(m, str)
        assert m == "try eye_convention='cam2target' or raise max_offset (min_overlap); read it with time_scale=1e-9"
        assert cli_text(m) == ("try --eye-convention cam2target or raise --max-offset; "
                               "read it with --eye-time-scale 1e-9")
        back = pickle.loads(pickle.dumps(m))
        assert back == m and cli_text(back) == cli_text(m)
        # An exception carrying it, and a hint whose stream only the reader of the file knows.
        assert cli_text(InvalidInputError(hinted("pass ", hint("time_scale", 1e-9))), stream="hand") == \
            "pass --hand-time-scale 1e-9"

    def test_plain_messages_of_axxb_cv_are_translated_too(self):
        text = "probably the wrong setup - pass setup='eye_to_hand' (the file format, the setup)"
        assert cli_text(text) == "probably the wrong setup - pass --setup eye_to_hand (the file format, the setup)"

    def test_a_typo_in_an_option_name_fails_at_once(self):
        with pytest.raises(KeyError, match="not an option"):
            hint("max_ofset")


class TestCommandLineSpeaksInFlags:
    def test_wrong_eye_convention(self, tmp_path):
        proc = run(HAND, EYE, "--eye-convention", "cam2target", "--json", tmp_path / "r.json")
        assert proc.returncode == 0, proc.stderr
        text = (tmp_path / "r.json").read_text(encoding="utf-8")
        # The cross-check's warning is printed once, on stderr.
        assert "try --eye-convention target2cam" in proc.stderr and "try --eye-convention" not in proc.stdout
        assert "--setup eye_to_hand" in proc.stdout  # axxb_cv's own diagnostic, translated
        assert _library_spellings(proc.stdout, proc.stderr, text) == []
        assert "--eye-convention target2cam" in json.loads(text)["crosscheck"]["verdict"]

    def test_the_library_keeps_its_own_spelling(self):
        hand, eye = read_poses(HAND), read_poses(EYE)
        r = realign(hand, eye, eye_convention="cam2target", delta=SAMPLE_DELTA)
        from axxb_cv.association import crosscheck
        verdict = crosscheck(r).verdict
        assert "eye_convention='target2cam'" in verdict and "--" not in verdict

    def test_streams_that_do_not_overlap(self, tmp_path):
        far = _rewrite_times(EYE, tmp_path / "far.csv", lambda t: f"{t + 1000.0:.6f}")
        proc = run(HAND, far)
        assert proc.returncode == 2
        assert "no offset within --max-offset 20 s" in proc.stderr and "raise --max-offset" in proc.stderr
        assert _library_spellings(proc.stderr) == []
        with pytest.raises(InvalidInputError, match="no offset within max_offset=20 s"):
            realign(read_poses(HAND), read_poses(far))

    def test_a_tum_file_read_as_csv(self, tmp_path):
        lines = EYE.read_text(encoding="utf-8").splitlines()
        lines[10] = lines[10].replace(",", " ")
        bad = tmp_path / "eye.csv"
        bad.write_text("\n".join(lines) + "\n", encoding="utf-8")
        proc = run(HAND, bad)
        assert proc.returncode == 2
        assert f"{bad}:11:" in proc.stderr and "pass --format tum" in proc.stderr
        assert _library_spellings(proc.stderr) == []


# ----------------------------------------------------------------------------------
# a time scale per file
# ----------------------------------------------------------------------------------
class TestTimeScales:
    def test_nanosecond_eye_with_seconds_hand_is_converted_with_one_warning(self, eye_ns, tmp_path,
                                                                           sample_json):
        # Epoch nanoseconds say their unit by their size: converted, said once, with the flag.
        proc = run(HAND, eye_ns, "--json", tmp_path / "r.json")
        assert proc.returncode == 0, proc.stderr
        both = proc.stdout + proc.stderr
        hint_lines = [ln for ln in both.splitlines() if "--eye-time-scale 1e-9" in ln]
        assert len(hint_lines) == 1 and "nanoseconds" in hint_lines[0] and "eye_ns.csv" in hint_lines[0]
        assert "--time-scale 1e-9" not in both.replace("--eye-time-scale", "")  # not for both files
        assert _library_spellings(proc.stderr) == []
        d = json.loads((tmp_path / "r.json").read_text(encoding="utf-8"))
        assert abs(d["time_offset_s"] - sample_json["time_offset_s"]) < 1e-5
        np.testing.assert_allclose(d["X"], sample_json["X"], atol=1e-5)

    def test_eye_time_scale_fixes_it(self, eye_ns, tmp_path, sample_json):
        proc = run(HAND, eye_ns, "--eye-time-scale", "1e-9", "--json", tmp_path / "r.json")
        assert proc.returncode == 0, proc.stderr
        d = json.loads((tmp_path / "r.json").read_text(encoding="utf-8"))
        assert d["inputs"]["eye"]["time_scale"] == 1e-9 and d["inputs"]["hand"]["time_scale"] == 1.0
        # Nanosecond stamps read through float64 lose < 0.3 us at 1.7e18: the same answer.
        assert abs(d["time_offset_s"] - sample_json["time_offset_s"]) < 1e-5
        np.testing.assert_allclose(d["X"], sample_json["X"], atol=1e-5)
        assert d["warnings"] == []

    def test_a_per_file_scale_overrides_time_scale(self, eye_ns, tmp_path):
        proc = run(HAND, eye_ns, "--time-scale", "1e-9", "--hand-time-scale", "1", "--json", tmp_path / "r.json")
        assert proc.returncode == 0, proc.stderr
        d = json.loads((tmp_path / "r.json").read_text(encoding="utf-8"))
        assert d["inputs"]["hand"]["time_scale"] == 1.0 and d["inputs"]["eye"]["time_scale"] == 1e-9
        assert abs(d["time_offset_s"] - SAMPLE_DELTA) < 2e-3

    def test_time_scale_for_both_when_both_need_it(self, tmp_path):
        hand = _rewrite_times(HAND, tmp_path / "hand_ns.csv", _epoch_ns)
        eye = _rewrite_times(EYE, tmp_path / "eye_ns.csv", _epoch_ns)
        proc = run(hand, eye)
        assert proc.returncode == 0, proc.stderr
        both = proc.stdout + proc.stderr
        assert both.count("add --time-scale 1e-9") == 1        # one warning for both files
        assert "--hand-time-scale" not in both and "--eye-time-scale" not in both

    def test_relative_milliseconds_are_told_by_the_rate(self, tmp_path):
        # Milliseconds since the start: no epoch to recognise, but 0.1 Hz is no robot's rate.
        t0 = read_poses(HAND).start
        hand = _rewrite_times(HAND, tmp_path / "hand_ms.csv", lambda t: f"{(t - t0) * 1e3:.3f}")
        proc = run(hand, EYE)
        assert proc.returncode == 2
        line = next(ln for ln in proc.stderr.splitlines() if "--hand-time-scale 0.001" in ln)
        assert "milliseconds" in line and "Hz" in line

    def test_stream_checks_on_synthetic_units(self):
        hand, eye, _ = simulate_streams(20.0, delta=0.3, hand_time_origin=1.7e9, random_state=1)
        assert stream_warnings(hand, eye) == []
        for factor, name in ((1e3, "milliseconds"), (1e6, "microseconds"), (1e9, "nanoseconds")):
            slow = hand.__class__(hand.t * factor, hand.T, name="hand.csv")
            (w,) = stream_warnings(slow, eye)
            assert isinstance(w, HintedText) and w.kind == "time_unit" and name in w
            assert f"time_scale={1 / factor:g}".replace("e-0", "e-") in w
            assert f"--hand-time-scale {1 / factor:g}".replace("e-0", "e-") in cli_text(w)
        # A scale that was applied wrongly is undone relative to it.
        wrong = eye.__class__(eye.t * 1e-9, eye.T, name="eye.csv")
        (w,) = stream_warnings(hand, wrong, eye_time_scale=1e-9)
        assert "read as nanoseconds" in w and cli_text(w).endswith("--eye-time-scale 1")

    def test_real_rates_are_plausible(self):
        low, high = PLAUSIBLE_RATE_HZ
        assert low <= 15 and high >= 1000  # cameras from 15 Hz, robots up to 1 kHz and beyond


# ----------------------------------------------------------------------------------
# --plot formats
# ----------------------------------------------------------------------------------
@pytest.mark.slow
@pytest.mark.parametrize("ext, magic", [("pdf", b"%PDF"), ("svg", b"<?xml"), ("eps", b"%!PS"),
                                        ("jpg", b"\xff\xd8\xff")])
def test_plot_writes_the_format_of_its_extension(tmp_path, ext, magic):
    path = tmp_path / f"figure.{ext}"
    proc = run(HAND, EYE, "--plot", path)
    assert proc.returncode == 0, proc.stderr
    data = path.read_bytes()
    assert data.startswith(magic) and len(data) > 10_000
    if ext == "svg":
        assert b"<svg" in data[:2000]
    assert sorted(p.name for p in tmp_path.iterdir()) == [path.name]


@pytest.mark.parametrize("name", ["figure.xyz", "figure"])
def test_plot_with_another_extension_exits_2_and_writes_nothing(tmp_path, name):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    proc = run(HAND, EYE, "--plot", tmp_path / name, "--json", tmp_path / "r.json", "-o", tmp_path / "a.csv")
    assert proc.returncode == 2
    assert str(tmp_path / name) in proc.stderr
    for ext in FigureCanvasAgg.get_supported_filetypes():  # every format matplotlib offers is listed
        assert f".{ext}" in proc.stderr
    assert proc.stdout == "" and list(tmp_path.iterdir()) == []


def test_a_figure_matplotlib_fails_to_write_exits_1_and_writes_nothing(tmp_path, capsys, monkeypatch):
    from matplotlib.figure import Figure

    def fail(self, *a, **kw):
        raise RuntimeError("'xelatex' not found")  # what .pgf does without LaTeX

    monkeypatch.setattr(Figure, "savefig", fail)
    code = cli.main([str(HAND), str(EYE), "--no-progress", "--plot", str(tmp_path / "f.pgf"),
                     "--json", str(tmp_path / "r.json")])
    assert code == 1
    assert "xelatex" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


# ----------------------------------------------------------------------------------
# one exit-code rule for every command
# ----------------------------------------------------------------------------------
def test_every_command_shares_the_exit_codes():
    import axxb_cv.__main__ as axxb_main
    from axxb_cv import exit_codes
    from axxb_cv.association import _calibrate_cli as calibrate_cli
    assert (exit_codes.EXIT_OK, exit_codes.EXIT_FAILURE, exit_codes.EXIT_BAD_INPUT) == (0, 1, 2)
    for module in (axxb_main, cli, calibrate_cli):
        for name in ("EXIT_OK", "EXIT_BAD_INPUT"):
            assert getattr(module, name) == getattr(exit_codes, name), (module.__name__, name)
    for module in (axxb_main, cli):  # the names they re-export
        assert (module.EXIT_OK, module.EXIT_FAILURE, module.EXIT_BAD_INPUT) == (0, 1, 2), module.__name__
        assert {"EXIT_OK", "EXIT_FAILURE", "EXIT_BAD_INPUT"} <= set(module.__all__), module.__name__


def test_the_exit_codes_module_depends_on_no_other_module():
    import ast

    from axxb_cv import exit_codes
    tree = ast.parse(Path(exit_codes.__file__).read_text(encoding="utf-8"))
    imported = [node for node in ast.walk(tree) if isinstance(node, (ast.Import, ast.ImportFrom))]
    assert [getattr(node, "module", None) for node in imported] == ["__future__"]
    assert exit_codes.__all__ == ["EXIT_OK", "EXIT_FAILURE", "EXIT_BAD_INPUT"]
    for name in exit_codes.__all__:  # the module notes document every code
        assert f"``{name}`` = {getattr(exit_codes, name)}" in exit_codes.__doc__


def _recording(tmp_path, **changes):
    data = json.loads(RECORDING.read_text(encoding="utf-8"))
    data.update(changes)
    for key, value in list(data.items()):
        if value is None:
            del data[key]
    path = tmp_path / "rec.json"
    path.write_text(json.dumps(data), encoding="utf-8")
    return path, data


class TestAxxbCvMainExitCodes:
    def test_success(self):
        proc = run(RECORDING, module="axxb_cv")
        assert proc.returncode == 0, proc.stderr
        assert "X = cam2gripper" in proc.stdout

    @pytest.mark.parametrize("case", ["missing file", "not JSON", "a list", "no T_target2cam", "2 poses",
                                      "NaN pose", "unknown method", "bad X_true", "bad flag"])
    def test_bad_input_exits_2(self, tmp_path, case):
        args = []
        if case == "missing file":
            path = tmp_path / "absent.json"
        elif case == "not JSON":
            path = tmp_path / "bad.json"
            path.write_text("{not json", encoding="utf-8")
        elif case == "a list":
            path = tmp_path / "list.json"
            path.write_text("[1, 2]", encoding="utf-8")
        elif case == "no T_target2cam":
            path, _ = _recording(tmp_path, T_target2cam=None)
        elif case == "2 poses":  # InvalidInputError from calibrate_hand_eye: was exit 1
            data = json.loads(RECORDING.read_text(encoding="utf-8"))
            path, _ = _recording(tmp_path, T_gripper2base=data["T_gripper2base"][:2],
                                 T_target2cam=data["T_target2cam"][:2])
        elif case == "NaN pose":
            data = json.loads(RECORDING.read_text(encoding="utf-8"))
            G = data["T_gripper2base"]
            G[3][0][3] = "NaN"
            path, _ = _recording(tmp_path, T_gripper2base=G)
        elif case == "unknown method":
            path, args = RECORDING, ["--method", "nope"]
        elif case == "bad X_true":
            path, _ = _recording(tmp_path, X_true=[[1, 0], [0, 1]])
        else:
            path, args = RECORDING, ["--setup", "sideways"]
        proc = run(path, *args, module="axxb_cv")
        assert proc.returncode == 2, (proc.returncode, proc.stderr)
        assert "error" in proc.stderr and "Traceback" not in proc.stderr
        assert proc.stdout == ""

    def test_calibration_failure_exits_1(self, tmp_path):
        # The robot never moves: nothing determines X (DegenerateMotionError).  (Pure
        # translations would determine X's rotation, which calibrate_hand_eye then solves.)
        data = json.loads(RECORDING.read_text(encoding="utf-8"))
        G = [data["T_gripper2base"][0]] * len(data["T_gripper2base"])
        C = [data["T_target2cam"][0]] * len(data["T_target2cam"])
        path, _ = _recording(tmp_path, T_gripper2base=G, T_target2cam=C)
        proc = run(path, "--method", "park", module="axxb_cv")
        assert proc.returncode == 1, proc.stderr
        assert "calibration failed" in proc.stderr and "Traceback" not in proc.stderr


class TestRealignExitCodes:
    """The same rule on axxb-realign: bad input 2, failed calibration 1."""

    def test_bad_input_exits_2(self, tmp_path):
        proc = run(HAND, tmp_path / "absent.csv")
        assert proc.returncode == 2 and "cannot read the file" in proc.stderr

    def test_calibration_failure_exits_1(self, tmp_path):
        lines = EYE.read_text(encoding="utf-8").splitlines()
        first = lines[2].split(",")
        still = tmp_path / "still.csv"
        still.write_text("\n".join(lines[:2] + [",".join([ln.split(",")[0]] + first[1:]) for ln in lines[2:]]) + "\n",
                         encoding="utf-8")
        proc = run(HAND, still)
        assert proc.returncode == 1 and "calibration failed" in proc.stderr


# ----------------------------------------------------------------------------------
# the default method
# ----------------------------------------------------------------------------------
def test_default_method_is_the_library_realign_default_and_help_says_why(vo_eye):
    # One rule for the library and the command: park, andreff when the scale is estimated
    # (the default method must be able to do what the other options ask).
    hand, eye = read_poses(HAND), read_poses(EYE)
    options = dict(delta=SAMPLE_DELTA, max_pairs=200)
    assert realign(hand, eye, **options).result.method == cli.DEFAULT_METHOD == "park"
    scaled = realign(hand, read_poses(vo_eye), estimate_scale=True, **options)
    assert scaled.result.method == cli.DEFAULT_SCALE_METHOD == "andreff"
    proc = run("--help")
    assert proc.returncode == 0
    help_text = " ".join(proc.stdout.split())
    assert "default: park" in help_text
    assert "maximum_likelihood" in help_text and "faster" in help_text
    assert "maximum_likelihood" in cli.__doc__ and "Method" in cli.__doc__


# ----------------------------------------------------------------------------------
# swapped files
# ----------------------------------------------------------------------------------
def test_swapped_files_warn_on_stderr_and_json(tmp_path):
    proc = run(EYE, HAND, "--json", tmp_path / "r.json")
    assert proc.returncode == 0, proc.stderr  # a warning: the hand may really be the slower one
    lines = [ln for ln in proc.stderr.splitlines() if ln.startswith("WARNING: ")]
    assert len(lines) == 1, proc.stderr
    assert "probably swapped" in lines[0] and "HAND" in lines[0] and "EYE" in lines[0]
    assert "29.97 Hz" in lines[0] and "99.45 Hz" in lines[0]
    assert "probably swapped" not in proc.stdout  # once, on stderr: not repeated in 2>&1
    # Both rates in the summary's stream lines.
    hand_line = next(ln for ln in proc.stdout.splitlines() if ln.startswith("hand "))
    eye_line = next(ln for ln in proc.stdout.splitlines() if ln.startswith("eye "))
    assert "29.97 Hz" in hand_line and "99.45 Hz" in eye_line
    d = json.loads((tmp_path / "r.json").read_text(encoding="utf-8"))
    assert any("probably swapped" in w for w in d["warnings"])
    assert d["crosscheck"]["agree"] is True  # the reason for the warning: nothing else catches it


def test_files_in_the_right_order_give_no_swap_warning(sample_json):
    assert not any("swapped" in w for w in sample_json["warnings"])


def test_eth_recording_gives_no_swap_warning_but_swapped_does():
    require("eth")
    folder = dataset_path("eth")
    hand = read_poses(folder / "robot_arm_complete_bag_color_and_ir_base_link_sr300_hinge.csv")
    eye = read_poses(folder / "robot_arm_complete_bag_color_and_ir_target_ir.csv")
    # A 50 Hz arm against a 30 Hz camera (1.67 times faster): the closest real pair of the project's data.
    assert stream_warnings(hand, eye) == []
    (w,) = stream_warnings(eye, hand)
    assert w.kind == "swapped_streams"


# ----------------------------------------------------------------------------------
# an eye of unknown scale
# ----------------------------------------------------------------------------------
# The sample's eye stream with its translations multiplied by this (a monocular odometry's scale).
VO_SCALE = 0.37


@pytest.fixture(scope="module")
def vo_eye(tmp_path_factory):
    """EYE with every translation times VO_SCALE, in the same CSV layout."""
    from axxb_cv.association import PoseStream, write_poses
    eye = read_poses(EYE)
    T = eye.T.copy()
    T[:, :3, 3] *= VO_SCALE
    path = tmp_path_factory.mktemp("vo") / "eye_vo.csv"
    write_poses(path, PoseStream(eye.t, T, name="eye"))
    return path


def test_estimate_scale_is_a_switch_of_the_table():
    assert FLAGS["estimate_scale"] == "--estimate-scale"
    assert cli_text("pass estimate_scale=True to estimate it") == "pass --estimate-scale to estimate it"
    assert hint("estimate_scale", True).render("cli") == "--estimate-scale"
    assert str(hinted(hint("estimate_scale", True))) == "estimate_scale=True"


def test_estimate_scale_recovers_the_offset_X_and_the_scale(tmp_path, vo_eye, sample_json):
    out = tmp_path / "r.json"
    proc = run(HAND, vo_eye, "--estimate-scale", "--json", out)
    assert proc.returncode == 0, proc.stderr
    d = json.loads(out.read_text(encoding="utf-8"))
    # The offset on rotation angles alone, as good as on both signals (2 ms; measured 0.5 ms);
    # X in the hand's unit as close to the run on the unscaled eye as both are to the truth
    # (0.1 deg, 1 mm); 1,000 pairs give the scale to ~0.1 % (measured 0.04 %).
    assert abs(d["time_offset_s"] - SAMPLE_DELTA) < 2e-3
    assert d["time_offset"]["channels"] == ["angle"]
    assert d["method"] == cli.DEFAULT_SCALE_METHOD == "andreff"
    X, X_ref = np.array(d["X"]), np.array(sample_json["X"])
    assert geo.rotation_distance_deg(X[:3, :3], X_ref[:3, :3]) < 0.1
    assert np.linalg.norm(X[:3, 3] - X_ref[:3, 3]) < 1e-3
    assert d["scale"] == pytest.approx(VO_SCALE, rel=5e-3) and 0 < d["scale_std"] < 1e-3
    assert d["crosscheck"]["agree"] is True and d["warnings"] == []
    assert "eye scale    lambda = 0.3" in proc.stdout and "(the hand's length unit)" in proc.stdout
    # Without the flag: no scale in the JSON, and both signals for the offset.
    assert sample_json["scale"] is None and sample_json["scale_std"] is None
    assert sample_json["time_offset"]["channels"] == ["angle", "screw"]


def test_without_the_flag_the_warning_names_the_scale_and_the_flag(tmp_path, vo_eye):
    proc = run(HAND, vo_eye, "--delta", SAMPLE_DELTA, "--json", tmp_path / "r.json")
    assert proc.returncode == 0, proc.stderr
    d = json.loads((tmp_path / "r.json").read_text(encoding="utf-8"))
    (note,) = [w for w in d["warnings"] if "unit mismatch" in w]
    assert "0.37 times" in note and "--estimate-scale" in note
    assert _library_spellings(proc.stdout, proc.stderr, *d["warnings"]) == []


def test_estimate_scale_with_a_method_that_cannot_exits_2_naming_the_flag(tmp_path, vo_eye):
    proc = run(HAND, vo_eye, "--estimate-scale", "--method", "park", "--json", tmp_path / "r.json")
    assert proc.returncode == 2
    assert "--estimate-scale" in proc.stderr and "andreff, maximum_likelihood" in proc.stderr
    assert _library_spellings(proc.stderr) == [] and not (tmp_path / "r.json").exists()


# ----------------------------------------------------------------------------------
# clocks that drift
# ----------------------------------------------------------------------------------
# A 4-minute session whose eye clock drifts by 500 ppm (120 ms over the recording), seed
# held out from the drift model's development (tests/test_clock_drift.py says which).
DRIFT_PPM = 500.0


@pytest.fixture(scope="module")
def drifting_files(tmp_path_factory):
    from axxb_cv.association import write_poses
    hand, eye, truth = simulate_streams(240.0, delta=0.8, clock_drift=DRIFT_PPM * 1e-6, hand_time_origin=1.7e9,
                                        random_state=9)
    folder = tmp_path_factory.mktemp("drift")
    write_poses(folder / "hand.csv", hand)
    write_poses(folder / "eye.csv", eye)
    return folder / "hand.csv", folder / "eye.csv", truth


def _run_in_process(capsys, *argv):
    code = cli.main([str(a) for a in argv] + ["--no-progress"])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_clock_drift_is_a_switch_of_the_table():
    assert FLAGS["clock_model"] == "--clock-drift"
    assert cli_text(hinted("use ", hint("clock_model", "offset+drift"))) == "use --clock-drift"
    assert cli_text("pass clock_model='offset+drift'") == "pass --clock-drift"
    assert str(hinted(hint("clock_model", "offset+drift"))) == "clock_model='offset+drift'"


def test_without_the_flag_a_drift_is_reported_with_the_flag_to_add(drifting_files, tmp_path, capsys):
    hand, eye, _ = drifting_files
    code, out, err = _run_in_process(capsys, hand, eye, "--json", tmp_path / "r.json")
    assert code == 0, err
    d = json.loads((tmp_path / "r.json").read_text(encoding="utf-8"))
    (line,) = [ln for ln in out.splitlines() if "the clocks drift" in ln]
    assert line.startswith("warning: cross-check: the clocks drift by about +5") and line.endswith("use --clock-drift")
    assert any("the clocks drift" in w and w.endswith("use --clock-drift") for w in d["warnings"])
    assert d["crosscheck"]["drift"]["significant"] is True
    assert d["crosscheck"]["warnings"] == [w[len("cross-check: "):] for w in d["warnings"] if "clocks drift" in w]
    assert d["clock_model"] == {"model": "offset", "delta_0_s": d["time_offset_s"],
                                "delta_0_std_s": d["time_offset"]["std_error_s"], "rate_ppm": 0.0,
                                "rate_std_ppm": None, "t_0_s": None}
    assert _library_spellings(out, err, *d["warnings"]) == []


def test_clock_drift_pairs_with_the_line(drifting_files, tmp_path, capsys):
    hand, eye, truth = drifting_files
    code, out, err = _run_in_process(capsys, hand, eye, "--clock-drift", "--json", tmp_path / "r.json",
                                     "-o", tmp_path / "aligned.csv")
    assert code == 0, err
    d = json.loads((tmp_path / "r.json").read_text(encoding="utf-8"))
    k = d["clock_model"]
    assert k["model"] == "offset+drift" and d["time_offset"]["model"] == "offset+drift"
    # 3 segments of 80 s: the rate to a few ppm (measured 1.2 ppm off, standard error 1.3 ppm).
    assert abs(k["rate_ppm"] - DRIFT_PPM) < 5.0 and 0 < k["rate_std_ppm"] < 5.0
    assert k["delta_0_s"] == d["time_offset_s"]
    assert abs(k["delta_0_s"] - truth.delta_at(k["t_0_s"])) < 2e-3 and 0 < k["delta_0_std_s"] < 1e-3
    assert len(k["segments"]) == 3 and all(s["used"] for s in k["segments"])
    assert f"rate = {k['rate_ppm']:+.3f} +- " in out and "clock drift  delta from" in out
    assert not any("clocks drift" in w for w in d["warnings"]) and d["crosscheck"]["agree"] is True
    # The aligned pairs on the hand clock: each is an eye stamp plus delta(t), which the true
    # offset puts within a millisecond (a single offset would be 60 ms off at the ends).
    t_hand = read_poses(tmp_path / "aligned_gripper2base.csv").t
    eye_t = read_poses(eye).t
    mapped = eye_t + truth.delta_at(eye_t)                      # true hand times, increasing
    j = np.clip(np.searchsorted(mapped, t_hand), 1, len(mapped) - 1)
    nearest = np.minimum(np.abs(mapped[j] - t_hand), np.abs(mapped[j - 1] - t_hand))
    assert np.max(nearest) < 1e-3
