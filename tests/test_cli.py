"""The ``axxb-realign`` command, run as a subprocess like a user runs it.

On ``sample_data/`` (streams written by ``sample_data/make_streams.py`` with a known offset
and X), on malformed files (exit 2, the file and the line named, no output left behind), on
a failed calibration (exit 1, no output), with the wrong eye convention (exit 0 and a loud
warning; exit 1 with ``--strict``), and on the real ETH recording
(``tests/data/ethz_robot_arm_real_streams``).
"""
from __future__ import annotations

import importlib.util
import json
import os
import shutil
import subprocess
import tempfile
import sys
from pathlib import Path

import numpy as np
import pytest

from axxb_cv import calibrate_hand_eye, geometry as geo
from axxb_cv.association import read_poses
from axxb_cv.association import _cli as cli, recording

from axxb_datasets import dataset_path, require
from axxb_testing import ETH_REFERENCE, assert_transform_close

REPO = Path(__file__).resolve().parents[1]
# Where the commands run: `python -m` puts its working folder first on sys.path, and the
# checkout's axxb_cv/ would shadow the installed package.
OUTSIDE = Path(tempfile.gettempdir())
SAMPLE = REPO / "sample_data"
HAND = SAMPLE / "hand_stream.csv"
EYE = SAMPLE / "eye_stream.csv"
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
JSON_KEYS = {"time_offset_s", "n_pairs", "X", "method", "crosscheck"}
CROSSCHECK_KEYS = {"rotation_deviation_deg", "translation_deviation", "agree"}


def _load_generator():
    spec = importlib.util.spec_from_file_location("make_streams", SAMPLE / "make_streams.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


make_streams = _load_generator()


def _env():
    # The installed package, as a user runs it: nothing from the checkout on sys.path (its
    # axxb_cv/ folder lacks the selection and association subpackages the install maps in).
    return {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}


def run_module(*args, module="axxb_cv.association._cli"):
    """``python -m axxb_cv.association._cli ARGS`` -> CompletedProcess (text, captured)."""
    return subprocess.run([sys.executable, "-m", module, *map(str, args)], capture_output=True, text=True,
                          env=_env(), cwd=OUTSIDE, timeout=300)


def _outputs(folder):
    return ["-o", folder / "aligned.csv", "--json", folder / "result.json", "--plot", folder / "figure.png"]


# ----------------------------------------------------------------------------------
# the sample streams
# ----------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def truth():
    return make_streams.make()[2]


@pytest.fixture(scope="module")
def sample_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("sample")
    proc = run_module(HAND, EYE, *_outputs(out))
    return proc, out


def test_sample_files_are_what_the_generator_writes():
    hand, eye, _ = make_streams.make()
    assert HAND.read_text(encoding="utf-8") == make_streams.stream_text(hand, "gripper2base (hand clock, "
                                                                              "seconds; metres)")
    assert EYE.read_text(encoding="utf-8") == make_streams.stream_text(eye, "target2cam (eye clock, seconds; metres)")
    # Small enough to ship: < 1 MB each.
    assert HAND.stat().st_size < 1e6 and EYE.stat().st_size < 1e6


class TestSample:
    def test_exit_code_and_summary(self, sample_run, truth):
        proc, _ = sample_run
        assert proc.returncode == 0, proc.stderr
        out = proc.stdout
        assert "X = cam2gripper" in out and "rotation vector" in out and "translation" in out
        assert "cross-check  AGREE" in out and "WARNING" not in out
        line = next(ln for ln in out.splitlines() if ln.startswith("time offset"))
        delta = float(line.split("=")[1].split()[0])
        assert abs(delta - truth.delta) < 2e-3

    def test_json_keys_types_and_numbers(self, sample_run, truth):
        _, out = sample_run
        d = json.loads((out / "result.json").read_text(encoding="utf-8"))
        assert JSON_KEYS <= set(d)
        assert isinstance(d["time_offset_s"], float) and isinstance(d["n_pairs"], int)
        assert isinstance(d["method"], str) and d["method"] == "park"
        X = np.array(d["X"])
        assert X.shape == (4, 4) and all(isinstance(v, float) for row in d["X"] for v in row)
        np.testing.assert_array_equal(X[3], [0, 0, 0, 1])
        c = d["crosscheck"]
        assert CROSSCHECK_KEYS <= set(c)
        assert c["agree"] is True
        assert isinstance(c["rotation_deviation_deg"], float) and isinstance(c["translation_deviation"], float)
        # 0.37 ms measured against the 2 ms required (a 30 Hz eye is a 33 ms period).
        assert abs(d["time_offset_s"] - truth.delta) < 2e-3
        # 1,000 pairs, 0.1 deg / 0.5 mm noise on both streams: measured 0.013 deg and 0.14 mm.
        assert_transform_close(X, truth.X, rot_deg=0.1, trans=1e-3)
        assert d["n_pairs"] == 1000 and d["eye_convention"] == "target2cam"
        np.testing.assert_allclose(d["translation"], X[:3, 3], rtol=0, atol=0)
        np.testing.assert_allclose(geo.so3_exp(np.array(d["rotation_vector_rad"])), X[:3, :3], atol=1e-12)

    def test_png_written(self, sample_run):
        _, out = sample_run
        data = (out / "figure.png").read_bytes()
        assert data[:8] == PNG_MAGIC
        assert len(data) > 20_000  # four panels of curves, not an empty canvas (measured 270 kB)

    def test_aligned_files_hold_the_pairs_X_was_calibrated_on(self, sample_run):
        _, out = sample_run
        d = json.loads((out / "result.json").read_text(encoding="utf-8"))
        G = read_poses(out / "aligned_gripper2base.csv")
        C = read_poses(out / "aligned_target2cam.csv")
        assert len(G) == len(C) == d["n_pairs"]
        np.testing.assert_array_equal(G.t, C.t)
        # On the hand clock: each row's time is an eye stamp plus delta.
        eye = read_poses(EYE)
        stamps = G.t - d["time_offset_s"]
        idx = np.searchsorted(eye.t, stamps)
        np.testing.assert_allclose(eye.t[idx], stamps, atol=1e-6)
        np.testing.assert_allclose(C.T, eye.T[idx], atol=1e-9)  # target2cam already: unchanged
        # Park on the written pairs gives the written X (files keep 17 significant digits).
        X = calibrate_hand_eye(G.T, C.T, method="park").X
        np.testing.assert_allclose(X, np.array(d["X"]), atol=1e-9)

    def test_nothing_else_is_left_in_the_folder(self, sample_run):
        _, out = sample_run
        assert sorted(p.name for p in out.iterdir()) == [
            "aligned_gripper2base.csv", "aligned_target2cam.csv", "figure.png", "result.json"]


def test_installed_script_gives_the_same_answer(tmp_path, sample_run):
    script = shutil.which("axxb-realign")
    if script is None:
        pytest.skip("axxb-realign is not on PATH (install the project: python -m pip install .)")
    proc = subprocess.run([script, str(HAND), str(EYE), "--json", str(tmp_path / "r.json")],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    d = json.loads((tmp_path / "r.json").read_text(encoding="utf-8"))
    ref = json.loads((sample_run[1] / "result.json").read_text(encoding="utf-8"))
    # The same computation, possibly a different copy of the code: equal to rounding.
    assert abs(d["time_offset_s"] - ref["time_offset_s"]) < 1e-9
    np.testing.assert_allclose(d["X"], ref["X"], atol=1e-9)


def test_python_dash_m_association_runs_the_cli():
    proc = run_module("--help", module="axxb_cv.association")
    assert proc.returncode == 0
    assert proc.stdout.startswith("usage: axxb-realign") and "--eye-convention" in proc.stdout


# ----------------------------------------------------------------------------------
# the cross-check verdict
# ----------------------------------------------------------------------------------
def test_wrong_eye_convention_warns_loudly_and_exits_0(tmp_path):
    proc = run_module(HAND, EYE, "--eye-convention", "cam2target", "--json", tmp_path / "r.json")
    # Documented choice: a disagreeing cross-check is a result (exit 0), reported loudly.
    assert proc.returncode == 0, proc.stderr
    # The warning once, on stderr (so once in 2>&1 too); the summary on stdout gives the figures.
    warning = [ln for ln in proc.stderr.splitlines() if ln.startswith("WARNING: cross-check DISAGREES")]
    assert len(warning) == 1
    assert "target2cam" in warning[0]  # names the convention to try
    assert "WARNING" not in proc.stdout and "cross-check  DISAGREES: " in proc.stdout
    c = json.loads((tmp_path / "r.json").read_text(encoding="utf-8"))["crosscheck"]
    assert c["agree"] is False and c["likely_causes"][0] == "eye_convention"


def test_strict_makes_a_disagreement_exit_1_and_write_nothing(tmp_path):
    proc = run_module(HAND, EYE, "--eye-convention", "cam2target", "--strict", *_outputs(tmp_path))
    assert proc.returncode == 1
    assert "WARNING: cross-check DISAGREES" in proc.stderr and "--strict" in proc.stderr
    assert list(tmp_path.iterdir()) == []


# ----------------------------------------------------------------------------------
# malformed input: exit 2, the file and the line, no output
# ----------------------------------------------------------------------------------
def _lines(path):
    return path.read_text(encoding="utf-8").splitlines()


def _nonmonotonic(lines):
    # A stamp far out of order (a neighbour's swap would be sorted with a warning).
    lines.insert(100, lines[20])
    return lines, 101, "more means a concatenated or corrupted recording"


def _columns(lines):
    lines[150] = ",".join(lines[150].split(",")[:7])
    return lines, 151, "expected 8 comma-separated numbers"


def _non_numeric(lines):
    f = lines[120].split(",")
    f[3] = "abc"
    lines[120] = ",".join(f)
    return lines, 121, "'abc', not a number"


def _nan(lines):
    f = lines[130].split(",")
    f[5] = "nan"
    lines[130] = ",".join(f)
    return lines, 131, "must be finite"


def _empty(lines):
    return [], None, "no pose lines"


MALFORMED = {"non-monotonic timestamps": _nonmonotonic, "wrong column count": _columns,
             "non-numeric field": _non_numeric, "NaN": _nan, "empty file": _empty}


# Every case in EYE; the reader is the same for HAND, where two cases show the argument is checked too.
@pytest.mark.parametrize("which, case", [("eye", c) for c in MALFORMED]
                         + [("hand", "non-monotonic timestamps"), ("hand", "wrong column count")])
def test_malformed_file_exits_2_naming_file_and_line(tmp_path, case, which):
    source = HAND if which == "hand" else EYE
    lines, line, rule = MALFORMED[case](_lines(source))
    bad = tmp_path / f"bad_{which}.csv"
    bad.write_text("\n".join(lines) + ("\n" if lines else ""), encoding="utf-8")
    out = tmp_path / "out"
    out.mkdir()
    args = (bad, EYE) if which == "hand" else (HAND, bad)
    proc = run_module(*args, *_outputs(out))
    assert proc.returncode == 2
    where = f"{bad}:{line}:" if line is not None else f"{bad}:"
    assert where in proc.stderr and rule in proc.stderr, proc.stderr
    assert proc.stdout == ""
    assert list(out.iterdir()) == []


def test_missing_file_exits_2_and_keeps_earlier_outputs(tmp_path):
    old = tmp_path / "result.json"
    old.write_text('{"from": "an earlier run"}\n', encoding="utf-8")
    missing = tmp_path / "no_such_file.csv"
    proc = run_module(HAND, missing, "--json", old, "--plot", tmp_path / "figure.png")
    assert proc.returncode == 2
    assert f"{missing}: cannot read the file" in proc.stderr
    # An earlier run's file is neither removed nor touched, and nothing new appears.
    assert old.read_text(encoding="utf-8") == '{"from": "an earlier run"}\n'
    assert sorted(p.name for p in tmp_path.iterdir()) == ["result.json"]


def test_file_warnings_reach_the_summary_and_the_json(tmp_path):
    lines = _lines(EYE)
    f = lines[40].split(",")
    f[4:8] = [f"{1.02 * float(v):.7f}" for v in f[4:8]]  # |q| = 1.02: repaired, but reported
    lines[40] = ",".join(f)
    eye = tmp_path / "eye.csv"
    eye.write_text("\n".join(lines) + "\n", encoding="utf-8")
    proc = run_module(HAND, eye, "--json", tmp_path / "r.json")
    assert proc.returncode == 0, proc.stderr
    assert f"warning: {eye}:41: 1 quaternion(s) far from unit norm" in proc.stdout
    d = json.loads((tmp_path / "r.json").read_text(encoding="utf-8"))
    assert any(w.startswith(f"{eye}:41: 1 quaternion(s)") for w in d["warnings"])
    assert abs(d["time_offset_s"] - make_streams.DELTA) < 2e-3


def test_calibration_failure_exits_1_and_writes_nothing(tmp_path):
    # An eye stream that never moves: no time offset can be told apart (DegenerateMotionError).
    lines = _lines(EYE)
    first = lines[2].split(",")
    still = lines[:2] + [",".join([ln.split(",")[0]] + first[1:]) for ln in lines[2:]]
    eye = tmp_path / "still.csv"
    eye.write_text("\n".join(still) + "\n", encoding="utf-8")
    out = tmp_path / "out"
    out.mkdir()
    proc = run_module(HAND, eye, *_outputs(out))
    assert proc.returncode == 1
    assert "calibration failed" in proc.stderr and "do not vary" in proc.stderr
    assert list(out.iterdir()) == []


# ----------------------------------------------------------------------------------
# in-process: the command line and the all-or-nothing outputs
# ----------------------------------------------------------------------------------
@pytest.mark.parametrize("argv, message", [
    (["--method", "nope"], "invalid choice: 'nope'"),
    (["--max-pairs", "2"], "expected 0 (no cap) or at least 3"),
    (["--max-offset", "-1"], "not a positive finite number"),
    (["--eye-convention", "eye2cam"], "invalid choice: 'eye2cam'"),
    (["--json", "no_such_folder/r.json"], "does not exist"),
])
def test_bad_command_line_exits_2(tmp_path, capsys, monkeypatch, argv, message):
    monkeypatch.chdir(tmp_path)
    assert cli.main([str(HAND), str(EYE), *argv]) == 2
    assert message in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_output_clashing_with_an_input_exits_2(tmp_path, capsys):
    hand = tmp_path / "hand.csv"
    shutil.copy(HAND, hand)
    assert cli.main([str(hand), str(EYE), "--json", str(hand)]) == 2
    assert "would overwrite HAND" in capsys.readouterr().err
    assert hand.read_bytes() == HAND.read_bytes()


def test_a_failure_while_writing_leaves_no_output(tmp_path, capsys, monkeypatch):
    # The plot is staged first, then the aligned files: fail on the second of those.
    calls = []

    def failing_write(path, stream, **kw):
        calls.append(path)
        if len(calls) == 2:
            raise OSError(28, "No space left on device")
        return real_write(path, stream, **kw)

    real_write = recording.write_poses  # the writer the command shares with the batch runner
    monkeypatch.setattr(recording, "write_poses", failing_write)
    assert cli.main([str(HAND), str(EYE), "--no-progress", *map(str, _outputs(tmp_path))]) == 1
    assert "No space left on device" in capsys.readouterr().err
    assert len(calls) == 2 and list(tmp_path.iterdir()) == []


def test_help_exits_0(capsys):
    assert cli.main(["--help"]) == 0
    assert "Exit codes" in capsys.readouterr().out


# ----------------------------------------------------------------------------------
# the real ETH recording (eye stream stored as cam2target)
# ----------------------------------------------------------------------------------
# The reference X is axxb_testing.ETH_REFERENCE: EXPECTED.txt, OpenCV PARK at dt = -0.02 s.


def test_eth_recording(tmp_path):
    require("eth")
    folder = dataset_path("eth")
    hand = folder / "robot_arm_complete_bag_color_and_ir_base_link_sr300_hinge.csv"
    eye = folder / "robot_arm_complete_bag_color_and_ir_target_ir.csv"
    proc = run_module(hand, eye, "--eye-convention", "cam2target", "--json", tmp_path / "r.json")
    assert proc.returncode == 0, proc.stderr
    d = json.loads((tmp_path / "r.json").read_text(encoding="utf-8"))
    # EXPECTED.txt: the residual minimum near dt = -0.02 s; measured -0.0169 s (std_error 1.8 ms).
    assert abs(d["time_offset_s"] - (-0.02)) <= 0.010
    # Measured 0.12 deg and 2.7 mm from EXPECTED.txt's dt = -0.02 s fit ("a soft check": 0.5 deg, 5 mm).
    assert_transform_close(d["X"], ETH_REFERENCE, rot_deg=0.5, trans=5e-3)
    assert d["crosscheck"]["agree"] is True, d["crosscheck"]["verdict"]
    assert "WARNING: cross-check" not in proc.stdout
