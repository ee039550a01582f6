"""One recording as library calls (:mod:`axxb_cv.association.recording`).

``realign_recording`` computes what ``axxb-realign HAND EYE`` computes and returns it as
objects: the run's failures as a ``RunError`` (never raised), its warnings as ``Note``
objects in both spellings, the time of each step; ``write_outputs`` writes the JSON the
command writes, byte for byte.  The options come from the command's parser, which raises
instead of exiting.
"""
from __future__ import annotations

import contextlib
import io
import json
import threading
import warnings
from pathlib import Path

import pytest

from axxb_cv.association import PoseStream, _cli as cli, read_poses, recording, write_poses
from axxb_cv.association.recording import (STEPS, Note, OptionsError, RecordingOptions, RunError, build_parser,
                                           options_from_flags, realign_recording, write_outputs)
from axxb_cv.errors import InvalidInputError

SAMPLE = Path(__file__).resolve().parents[1] / "sample_data"
HAND = SAMPLE / "hand_stream.csv"
EYE = SAMPLE / "eye_stream.csv"
# The sample streams' clock offset (STREAMS.md).
SAMPLE_DELTA = 1.234


def _command(argv):
    """``(exit code, stdout, stderr)`` of ``axxb-realign ARGV`` in this process."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = cli.main([str(a) for a in argv])
    return code, out.getvalue(), err.getvalue()


@pytest.fixture(scope="module")
def nanosecond_hand(tmp_path_factory):
    """The sample hand stream with its stamps in nanoseconds: a run warns, naming --hand-time-scale."""
    path = tmp_path_factory.mktemp("ns") / "hand_ns.csv"
    hand = read_poses(HAND)
    write_poses(path, PoseStream(hand.t * 1e9, hand.T, name="hand"))
    return path


def test_a_run_writes_the_json_of_the_command(tmp_path):
    steps = []
    run = realign_recording(HAND, EYE, progress=steps.append)
    assert run.ok and run.error is None and run.exception is None and run.agree
    assert abs(run.realignment.delta - SAMPLE_DELTA) < 2e-3
    assert steps == list(STEPS) and list(run.timings) == list(STEPS)
    ours, theirs = tmp_path / "library.json", tmp_path / "command.json"
    document = write_outputs(run, {"json": str(ours)})
    assert ours.read_text(encoding="utf-8") == json.dumps(document, indent=2) + "\n"
    code, _, err = _command([HAND, EYE, "--json", theirs, "--no-progress"])
    assert code == 0, err
    # Byte for byte, but for the path of the JSON itself in its "outputs".
    ours_text = ours.read_text(encoding="utf-8").replace(json.dumps(str(ours)), json.dumps(str(theirs)))
    assert ours_text == theirs.read_text(encoding="utf-8")


def test_warnings_are_notes_in_both_spellings(nanosecond_hand):
    run = realign_recording(nanosecond_hand, EYE)
    assert run.ok and run.time_scales == (1e-9, 1.0)
    (note,) = [n for n in run.warnings if n.kind == "time_unit_detected"]
    assert isinstance(note, Note) and note.stream == "hand"
    assert str(note).endswith("pass --hand-time-scale 1e-9") and note.text("library").endswith("time_scale=1e-9")
    assert run.to_dict()["warnings"] == [str(n) for n in run.warnings]


def test_a_failure_is_returned_with_its_exit_code(tmp_path, nanosecond_hand):
    broken = tmp_path / "eye.csv"
    broken.write_text("t,x,y,z,qx,qy,qz,qw\n0,0,0,0,0,0,0,1\nthis is not a pose\n")
    run = realign_recording(HAND, broken)
    assert not run.ok and run.realignment is None and run.warnings == ()
    assert (run.error.type, run.error.exit_code) == ("PoseFileError", 2) and f"{broken}:3:" in str(run.error)
    with pytest.raises(ValueError, match="has no outputs"):
        write_outputs(run, {"json": str(tmp_path / "r.json")})
    # A step that fails keeps the warnings of the steps before it: the time unit given is
    # wrong, the streams cannot be aligned, and the check of the stamps says why.
    run = realign_recording(nanosecond_hand, EYE, RecordingOptions(time_scale=1.0))
    assert run.error.exit_code == 2 and run.error.type == "InvalidInputError"
    assert any("--hand-time-scale 1e-9" in str(n) for n in run.warnings)
    code, _, err = _command([nanosecond_hand, EYE, "--time-scale", "1", "--no-progress"])
    assert code == 2
    assert err.splitlines() == [f"axxb-realign: warning: {n}" for n in run.warnings] + [
        f"axxb-realign: error: {run.error}"]


def test_an_internal_error_is_returned_and_the_command_raises_it(monkeypatch):
    def broken_realign(*args, **kwargs):
        raise RuntimeError("a bug")

    monkeypatch.setattr(recording, "realign", broken_realign)
    run = realign_recording(HAND, EYE)
    assert run.error == RunError("RuntimeError", "a bug", None, "internal error: RuntimeError: a bug")
    assert isinstance(run.exception, RuntimeError)
    with pytest.raises(RuntimeError, match="a bug"):
        _command([HAND, EYE, "--no-progress"])


def test_the_error_of_each_exception():
    assert RunError.from_exception(InvalidInputError("bad")).exit_code == 2
    assert str(RunError.from_exception(OSError(28, "No space left on device"))).startswith("cannot write the outputs")
    assert RunError.from_exception(ValueError("no")) is None
    assert str(RunError.internal(KeyError("k"), "the worker process failed")) == (
        "the worker process failed: KeyError: 'k'")


def test_options_come_from_the_commands_parser():
    assert RecordingOptions.from_args(build_parser().parse_args([])) == RecordingOptions()
    assert options_from_flags(["--max-offset=5", "--clock-drift", "--hand-frames=a,b"]) == RecordingOptions(
        max_offset=5.0, clock_drift=True, hand_frames="a,b")
    with pytest.raises(OptionsError, match=r"^argument --max-offset: -1.0 is not a positive finite number$"):
        options_from_flags(["--max-offset=-1"])
    with pytest.raises(InvalidInputError, match="unrecognized arguments: --nope"):
        options_from_flags(["--nope"])


def test_runs_in_threads_keep_their_own_warnings(nanosecond_hand):
    alone = {"ns": realign_recording(nanosecond_hand, EYE).warnings, "plain": realign_recording(HAND, EYE).warnings}
    filters, hook = list(warnings.filters), warnings.showwarning
    # Python's warning filters and hook are the process's: without turns, one run's warnings
    # land in another's, and the hook of a finished run stays installed.
    runs = {}
    inputs = [(f"{k}{i}", h) for i in range(2) for k, h in (("ns", nanosecond_hand), ("plain", HAND))]
    threads = [threading.Thread(target=lambda k=k, h=h: runs.__setitem__(k, realign_recording(h, EYE)))
               for k, h in inputs]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert {k: r.warnings for k, r in runs.items()} == {k: alone[k[:-1]] for k, _ in inputs}
    assert warnings.filters == filters and warnings.showwarning is hook  # the process's as they were
