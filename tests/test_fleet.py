"""Batches of recordings (:mod:`axxb_cv.association.fleet`): one JSON each, one summary.

A manifest of six simulated recordings (25 s each, with per-recording options in its
columns: an eye stored as cam2target, a narrow offset search, another method, a hand file
in nanoseconds) and one broken file runs in this process and on a two-worker Dask
``LocalCluster`` on the loopback interface: the results must be identical, the broken
recording failed with its message, the others ok, exit code 1.  Bad manifests are refused
before anything runs, naming the line.

The results are library objects: :func:`run_batch` returns them from library calls (no
command run inside, no output captured, no JSON read back), and the tests read them
directly; the files are read where the files are what is tested.
"""
from __future__ import annotations

import contextlib
import csv
import io
import json
import os
import pickle
import shutil

import pytest

from axxb_cv.association import PoseStream, _cli as cli, write_poses
from axxb_cv.association import fleet
from axxb_cv.association.fleet import (SUMMARY_COLUMNS, DuplicateNameError, ManifestError, MissingColumnError,
                                       UnknownOptionError, read_manifest, run_batch)
from axxb_cv.association import _cli as cli, _fleet_cli as fleet_cli
from axxb_cv.association.fleet import Recording, run_recording
from axxb_cv.association.recording import STEPS, Note, RecordingOptions, RunError
from axxb_cv.errors import InvalidInputError
from axxb_cv.synthetic import simulate_streams

DURATION = 25.0
# name -> (simulation keywords, manifest cells of the option columns)
RECORDINGS = {
    "plain": ({"delta": 0.4, "random_state": 11}, {}),
    "cam2target": ({"delta": -1.1, "eye_convention": "cam2target", "random_state": 12},
                   {"eye_convention": "cam2target"}),
    "narrow": ({"delta": 2.5, "random_state": 13}, {"max_offset": "5"}),
    "tsai": ({"delta": 0.9, "random_state": 14}, {"method": "tsai"}),
    "nanoseconds": ({"delta": -0.3, "random_state": 15}, {"hand_time_scale": "1e-9"}),
}
BROKEN = "broken"
OPTION_COLUMNS = ("eye_convention", "max_offset", "method", "hand_time_scale")
# |delta - truth| on 25 s of simulated streams (0.5 ms jitter): well under a hand period.
DELTA_TOL_S = 5e-3


def _write_recording(folder, name, kwargs):
    hand, eye, truth = simulate_streams(DURATION, **kwargs)
    sub = folder / name
    sub.mkdir()
    if name == "nanoseconds":
        hand = PoseStream(hand.t * 1e9, hand.T, name="hand")
    write_poses(sub / "hand.csv", hand)
    write_poses(sub / "eye.csv", eye)
    return truth


def _write_manifest(path, rows, columns=("name", "hand", "eye") + OPTION_COLUMNS):
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(columns)
        w.writerows(rows)


@pytest.fixture(scope="module")
def recordings(tmp_path_factory):
    """The folder, the manifest (relative paths) and the truths of the six recordings."""
    folder = tmp_path_factory.mktemp("fleet")
    truths = {name: _write_recording(folder, name, kw) for name, (kw, _) in RECORDINGS.items()}
    (folder / BROKEN).mkdir()
    shutil.copy(folder / "plain" / "hand.csv", folder / BROKEN / "hand.csv")
    (folder / BROKEN / "eye.csv").write_text("t,x,y,z,qx,qy,qz,qw\n0,0,0,0,0,0,0,1\nthis is not a pose\n")
    rows = [[name, f"{name}/hand.csv", f"{name}/eye.csv", *(cells.get(c, "") for c in OPTION_COLUMNS)]
            for name, (_, cells) in RECORDINGS.items()]
    rows.insert(3, [BROKEN, f"{BROKEN}/hand.csv", f"{BROKEN}/eye.csv", "", "", "", ""])
    manifest = folder / "fleet.csv"
    _write_manifest(manifest, rows)
    return folder, manifest, truths


@pytest.fixture(scope="module")
def in_process(recordings, tmp_path_factory):
    """The batch run in this process (``workers=0``), with a stale JSON of the broken one beforehand."""
    _, manifest, _ = recordings
    out = tmp_path_factory.mktemp("in_process")
    (out / f"{BROKEN}.json").write_text("{}\n")  # as an earlier batch might have left it
    return run_batch(manifest, output_dir=out, workers=0, progress=False), out


def _json(path):
    data = json.loads(path.read_text())
    data.pop("outputs")  # where it was written: the only field that differs between runs
    return data


def _summary(out):
    return (out / "summary.csv").read_text()


# ----------------------------------------------------------------------------------
# one run, in this process
# ----------------------------------------------------------------------------------
def test_the_broken_recording_fails_with_its_message_and_the_others_succeed(in_process, recordings):
    report, out = in_process
    folder, _, truths = recordings
    assert report.exit_code == 1
    assert report.where == "this process"
    assert [r.name for r in report.results] == ["plain", "cam2target", "narrow", BROKEN, "tsai", "nanoseconds"]
    assert [r.name for r in report.failed] == [BROKEN]
    bad = report[BROKEN]
    assert bad.exit_code == 2 and bad.json is None and bad.document is None
    assert isinstance(bad.error, RunError) and (bad.error.type, bad.error.exit_code) == ("PoseFileError", 2)
    assert f"{folder / BROKEN / 'eye.csv'}:3:" in str(bad.error)  # the file and the line
    assert not (out / f"{BROKEN}.json").exists()  # the stale one is gone: the folder matches the summary
    for name, truth in truths.items():
        r = report[name]
        assert r.ok and r.exit_code == 0 and r.crosscheck_agree, (name, r.error, r.crosscheck_verdict)
        assert abs(r.delta_s - truth.delta) < DELTA_TOL_S, name
        assert (out / f"{name}.json").exists()


def test_the_manifest_columns_reach_the_recordings(in_process):
    report, _ = in_process
    assert report["cam2target"].document["eye_convention"] == "cam2target"
    assert report["tsai"].method == "tsai"
    assert report["plain"].method == cli.DEFAULT_METHOD
    assert report["nanoseconds"].document["inputs"]["hand"]["time_scale"] == 1e-9


def test_the_results_are_the_library_objects(in_process):
    report, out = in_process
    for r in report.ok:
        d = r.document
        assert r.error is None and r.json == str(out / f"{r.name}.json")
        assert r.delta_s == d["time_offset_s"] and r.n_pairs == d["n_pairs"] and r.X == tuple(map(tuple, d["X"]))
        assert r.crosscheck_agree is d["crosscheck"]["agree"] is True
        assert all(isinstance(w, Note) for w in r.warnings)
        assert [str(w) for w in r.warnings] == d["warnings"]
        assert set(STEPS) | {"write outputs"} == set(r.timings) and all(t >= 0 for t in r.timings.values())
        assert r.seconds >= sum(r.timings.values())
        # What the JSON holds is the document, as the writer shared with axxb-realign wrote it.
        assert (out / f"{r.name}.json").read_text(encoding="utf-8") == json.dumps(d, indent=2) + "\n"
    # The results travel between processes (the worker pool, a cluster) unchanged.
    assert pickle.loads(pickle.dumps(report.results)) == report.results


def test_a_batch_is_library_calls_only(recordings, tmp_path, monkeypatch):
    # No command runs inside a recording's task, and nothing is read back from a file it wrote.
    def refuse(*args, **kwargs):
        raise AssertionError("a batch must not call this")

    monkeypatch.setattr(cli, "main", refuse)
    monkeypatch.setattr(json, "load", refuse)
    monkeypatch.setattr(json, "loads", refuse)
    folder = recordings[0]
    manifest = tmp_path / "two.csv"
    _write_manifest(manifest, [["plain", folder / "plain/hand.csv", folder / "plain/eye.csv"],
                               [BROKEN, folder / BROKEN / "hand.csv", folder / BROKEN / "eye.csv"]],
                    columns=("name", "hand", "eye"))
    report = run_batch(manifest, output_dir=tmp_path / "out", workers=0, progress=False)
    assert [r.status for r in report.results] == ["ok", "failed"], [str(r.error) for r in report.results]
    assert report[BROKEN].error.type == "PoseFileError"


def test_an_interrupt_stops_the_batch_and_the_command_says_so(recordings, tmp_path, monkeypatch, capsys):
    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(fleet, "realign_recording", interrupted)
    folder = recordings[0]
    manifest = tmp_path / "one.csv"
    _write_manifest(manifest, [["plain", folder / "plain/hand.csv", folder / "plain/eye.csv"]],
                    columns=("name", "hand", "eye"))
    rec, = read_manifest(manifest)
    r = run_recording(rec, str(tmp_path / "plain.json"))
    assert (r.status, r.exit_code, str(r.error)) == ("failed", 130, "interrupted")
    with pytest.raises(KeyboardInterrupt):
        run_batch(manifest, output_dir=tmp_path / "out", workers=0, progress=False)
    assert fleet_cli.main(["--batch", str(manifest), "--output-dir", str(tmp_path / "out"), "--workers", "0",
                           "--no-progress"]) == 130
    assert "interrupted; the recordings finished so far have their JSON" in capsys.readouterr().err
    assert not (tmp_path / "out" / "summary.csv").exists()


def test_a_strict_recording_that_disagrees_fails_with_its_warnings(recordings, tmp_path):
    folder = recordings[0]
    json_path = tmp_path / "strict.json"
    json_path.write_text("{}\n")  # an earlier run's
    rec = Recording("strict", str(folder / "plain/hand.csv"), str(folder / "plain/eye.csv"),
                    (("eye_convention", "cam2target"), ("strict", "true")))
    assert rec.realign_options() == RecordingOptions(eye_convention="cam2target", strict=True)
    r = run_recording(rec, str(json_path))
    assert r.status == "failed" and r.exit_code == 1 and r.document is None and r.json is None
    assert r.error == RunError("strict", r.error.message, 1, "--strict: the cross-check disagrees; no output written")
    assert str(r.error.message) == "strict=True: the cross-check disagrees; no output written"
    assert r.warnings and all(isinstance(w, Note) for w in r.warnings)  # why it disagrees
    assert not json_path.exists()


def test_the_summary_has_a_row_per_recording_in_manifest_order(in_process):
    report, out = in_process
    with open(out / "summary.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert tuple(rows[0]) == SUMMARY_COLUMNS
    assert [r["name"] for r in rows] == [r.name for r in report.results]
    by_name = {r["name"]: r for r in rows}
    bad = by_name[BROKEN]
    assert bad["status"] == "failed" and bad["exit_code"] == "2" and bad["error"] == str(report[BROKEN].error)
    assert bad["json"] == "" and bad["delta_s"] == ""
    ok = by_name["plain"]
    data = report["plain"].document
    assert ok["status"] == "ok" and ok["error"] == "" and ok["json"] == "plain.json"
    assert float(ok["delta_s"]) == data["time_offset_s"]  # exactly: numbers are written in full
    assert [float(ok[c]) for c in ("tx", "ty", "tz")] == data["translation"]
    assert [float(ok[c]) for c in ("rx_rad", "ry_rad", "rz_rad")] == data["rotation_vector_rad"]
    assert float(ok["rms_rotation_deg"]) == data["rms_rotation_deg"]
    assert ok["crosscheck_agree"] == "true" and ok["crosscheck_verdict"] == data["crosscheck"]["verdict"]


def test_a_recordings_json_is_the_one_axxb_realign_writes_for_it_alone(in_process, recordings, tmp_path):
    _, out = in_process
    folder = recordings[0]
    alone = tmp_path / "alone.json"
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        code = cli.main([str(folder / "cam2target" / "hand.csv"), str(folder / "cam2target" / "eye.csv"),
                         "--eye-convention", "cam2target", "--json", str(alone), "--no-progress"])
    assert code == 0
    assert _json(alone) == _json(out / "cam2target.json")


# ----------------------------------------------------------------------------------
# the same batch elsewhere
# ----------------------------------------------------------------------------------
@pytest.mark.slow
def test_a_dask_cluster_gives_the_results_of_this_process(in_process, recordings, tmp_path):
    distributed = pytest.importorskip("distributed", reason="needs the [dask] extra (dask[distributed])")
    report0, out0 = in_process
    with distributed.LocalCluster(n_workers=2, processes=True, threads_per_worker=1, host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        report = run_batch(recordings[1], output_dir=tmp_path, scheduler=cluster.scheduler_address, progress=False)
        # A client of the cluster works as well as its address (and stays open: it is the caller's).
        one = tmp_path / "one.csv"
        _write_manifest(one, [[BROKEN, recordings[0] / BROKEN / "hand.csv", recordings[0] / BROKEN / "eye.csv"]],
                        columns=("name", "hand", "eye"))
        with distributed.Client(cluster, set_as_default=False) as client:
            by_client = run_batch(one, output_dir=tmp_path / "by_client", scheduler=client, progress=False)
            assert client.status == "running"
    assert by_client.where == cluster.scheduler_address
    assert by_client[BROKEN].error == report0[BROKEN].error
    assert report.where == cluster.scheduler_address
    assert report.exit_code == 1 and [r.name for r in report.failed] == [BROKEN]
    assert report[BROKEN].error == report0[BROKEN].error
    assert _summary(tmp_path) == _summary(out0)
    for r in report0.ok:
        assert _json(tmp_path / f"{r.name}.json") == _json(out0 / f"{r.name}.json"), r.name


@pytest.mark.slow
@pytest.mark.parametrize("backend", ["dask", "process_pool"])
def test_the_default_local_run(backend, in_process, recordings, tmp_path, monkeypatch):
    # Two recordings (one ok, the broken one): what is tested is the local start-up of each backend.
    if backend == "dask":
        pytest.importorskip("distributed", reason="needs the [dask] extra (dask[distributed])")
    else:
        monkeypatch.setattr(fleet, "_has_dask", lambda: False)  # as without the [dask] extra
    folder, _, _ = recordings
    manifest = tmp_path / "two.csv"
    _write_manifest(manifest, [["plain", folder / "plain/hand.csv", folder / "plain/eye.csv"],
                               [BROKEN, folder / BROKEN / "hand.csv", folder / BROKEN / "eye.csv"]],
                    columns=("name", "hand", "eye"))
    environ = dict(os.environ)
    report = run_batch(manifest, output_dir=tmp_path / "out", workers=2, progress=False)
    assert dict(os.environ) == environ  # the workers' environment is theirs: the caller's stays as it was
    assert report.where.startswith("2 local worker processes")
    assert ("dask" in report.where) == (backend == "dask")
    assert report.exit_code == 1 and [r.status for r in report.results] == ["ok", "failed"]
    assert _json(tmp_path / "out" / "plain.json") == _json(in_process[1] / "plain.json")


# ----------------------------------------------------------------------------------
# a folder of recordings, through the command
# ----------------------------------------------------------------------------------
def test_a_folder_manifest_through_the_command(recordings, tmp_path, capsys):
    folder = recordings[0]
    root = tmp_path / "recordings"
    shutil.copytree(folder / "plain", root / "a")
    (root / "b").mkdir()
    shutil.copy(folder / "plain" / "hand.csv", root / "b" / "hand.csv")  # no eye file
    (root / ".hidden").mkdir()
    out = root / "results"  # inside the folder: not a recording
    # axxb-realign --batch: the command hands a batch to the fleet's own parser.
    code = cli.main(["--batch", str(root), "--output-dir", str(out), "--workers", "0", "--no-progress",
                     "--max-offset", "5"])
    captured = capsys.readouterr()
    assert code == 1
    assert sorted(p.name for p in out.iterdir()) == ["a.json", "summary.csv"]
    assert "2 recordings" in captured.out and "1 ok, 1 failed" in captured.out
    assert "axxb-realign: error: b: no eye file" in captured.err
    with open(out / "summary.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert [(r["name"], r["status"]) for r in rows] == [("a", "ok"), ("b", "failed")]


def test_the_command_refuses_a_bad_manifest_with_exit_2(tmp_path, capsys):
    manifest = tmp_path / "m.csv"
    manifest.write_text("name,hand,eye,methd\nr,h.csv,e.csv,park\n")
    out = tmp_path / "out"
    assert fleet_cli.main(["--batch", str(manifest), "--output-dir", str(out), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert f"{manifest}:1: column 'methd' is not an option" in err
    assert not out.exists()  # nothing ran


# ----------------------------------------------------------------------------------
# bad manifests: refused before anything runs, naming the line
# ----------------------------------------------------------------------------------
@pytest.mark.parametrize("text, error, where, words", [
    ("name,hand\nr,h.csv\n", MissingColumnError, ":1:", "lacks the column eye"),
    ("name;hand;eye\nr;h.csv;e.csv\n", MissingColumnError, ":1:", "must be comma-separated"),
    ("name,hand,eye,methd\nr,h.csv,e.csv,park\n", UnknownOptionError, ":1:", "'methd' is not an option"),
    ("name,hand,eye,json\nr,h.csv,e.csv,x.json\n", UnknownOptionError, ":1:", "'json' is not an option"),
    ("name,hand,eye\nr1,h.csv,e.csv\n# a comment\nR1,h2.csv,e2.csv\n", DuplicateNameError, ":4:",
     "also on line 2"),
    ("name,hand,eye,max_offset\nr1,h.csv,e.csv,\nr2,h.csv,e.csv,abc\n", ManifestError, ":3:",
     "column max_offset: 'abc' is not a number"),
    ("name,hand,eye,method\nr1,h.csv,e.csv,nope\n", ManifestError, ":2:", "column method: invalid choice: 'nope'"),
    ("name,hand,eye,strict\nr1,h.csv,e.csv,maybe\n", ManifestError, ":2:", "expected true or false"),
    ("name,hand,eye\nr1,h.csv\n", ManifestError, ":2:", "2 cells; the header has 3"),
    ("name,hand,eye\nr1,,e.csv\n", MissingColumnError, ":2:", "the hand cell is empty"),
    ("name,hand,eye\nsub/r1,h.csv,e.csv\n", ManifestError, ":2:", "path separator"),
    ("name,hand,eye\n", ManifestError, "", "no recordings"),
    ("", ManifestError, "", "empty manifest"),
])
def test_a_bad_manifest_is_refused_naming_the_line(text, error, where, words, tmp_path):
    manifest = tmp_path / "manifest.csv"
    manifest.write_text(text)
    with pytest.raises(error) as info:
        run_batch(manifest, output_dir=tmp_path / "out", workers=0, progress=False)
    message = str(info.value)
    assert message.startswith(f"{manifest}{where}"), message
    assert words in message
    assert isinstance(info.value, InvalidInputError)
    assert not (tmp_path / "out").exists()


def test_bad_defaults_and_places_are_refused(tmp_path):
    manifest = tmp_path / "manifest.csv"
    manifest.write_text("name,hand,eye\nr1,h.csv,e.csv\n")
    with pytest.raises(UnknownOptionError, match="'methd' is not an option"):
        read_manifest(manifest, methd="park")
    with pytest.raises(ManifestError, match=r"max_offset=-1.0: -1.0 is not a positive finite number"):
        read_manifest(manifest, max_offset=-1.0)
    for kwargs, words in (({"workers": -1}, "workers=-1"), ({"workers": 2, "scheduler": "tcp://h:8786"},
                                                             "has its own workers"),
                          ({"scheduler": "synchronous"}, "workers=0 runs")):
        with pytest.raises(InvalidInputError, match=words):
            run_batch(manifest, output_dir=tmp_path / "out", progress=False, **kwargs)
    with pytest.raises(ManifestError, match="no such file or folder"):
        read_manifest(tmp_path / "missing.csv")


def test_options_resolve_cells_over_defaults(tmp_path):
    manifest = tmp_path / "sub" / "manifest.csv"
    manifest.parent.mkdir()
    elsewhere = tmp_path / "elsewhere" / "h.csv"  # an absolute path stays as it is
    manifest.write_text("name,hand,eye,estimate_scale,max_offset,delta\n"
                        "a,h.csv,../e.csv,false,,\n"
                        f"b,{elsewhere},e.csv,,7.5,-0.25\n")
    a, b = read_manifest(manifest, estimate_scale=True, max_offset=2.0, method="andreff")
    assert a.hand == str(manifest.parent / "h.csv") and a.eye == str(tmp_path / "e.csv")
    assert a.options == (("method", "andreff"), ("max_offset", "2.0"))  # the cell turned the switch off
    assert b.hand == str(elsewhere)
    assert b.options == (("method", "andreff"), ("max_offset", "7.5"), ("delta", "-0.25"), ("estimate_scale", "true"))
    assert b.argv("r.json") == [str(elsewhere), str(manifest.parent / "e.csv"), "--method=andreff",
                                "--max-offset=7.5", "--delta=-0.25", "--estimate-scale", "--json", "r.json",
                                "--no-progress"]
    # The options a recording runs with: the command's parser reads the texts.
    assert b.realign_options() == RecordingOptions(method="andreff", max_offset=7.5, delta=-0.25,
                                                   estimate_scale=True)
    assert a.realign_options() == RecordingOptions(method="andreff", max_offset=2.0)


def test_the_sample_manifest_of_the_readme_runs(tmp_path):
    # sample_data/fleet.csv: the sample streams twice (the second with method=park and the
    # drift model) and the sample bag (frames in quoted cells); the streams' offset is 1.234 s.
    pytest.importorskip("rosbags")
    manifest = os.path.join(os.path.dirname(__file__), os.pardir, "sample_data", "fleet.csv")
    report = run_batch(manifest, output_dir=tmp_path, workers=0, progress=False)
    assert [r.name for r in report.results] == ["streams", "streams_park_drift", "bag"]
    assert report.exit_code == 0, [r.error for r in report.results]
    assert all(abs(r.delta_s - 1.234) < 2e-3 for r in report.results)
    drift = report["streams_park_drift"].document
    assert drift["method"] == "park" and drift["clock_model"]["model"] == "offset+drift"
    assert report["streams"].document["clock_model"]["model"] == "offset"


def test_bag_and_drift_options_are_manifest_columns():
    for keyword in ("hand_frames", "eye_frames", "hand_topic", "eye_topic", "receive_time",
                    "clock_model", "hand_columns", "eye_columns", "columns"):
        assert keyword in fleet.RECORDING_OPTIONS
    rec = fleet.Recording("r", "/a.bag", "/a.bag", (("clock_model", "true"), ("hand_frames", "base_link,tool0"),
                                                     ("receive_time", "true"), ("eye_columns", "t,x,y,z,qx,qy,qz,qw")))
    assert rec.argv("/o.json") == ["/a.bag", "/a.bag", "--clock-drift", "--hand-frames=base_link,tool0",
                                   "--receive-time", "--eye-columns=t,x,y,z,qx,qy,qz,qw",
                                   "--json", "/o.json", "--no-progress"]
    assert rec.realign_options() == RecordingOptions(clock_drift=True, hand_frames="base_link,tool0",
                                                     receive_time=True, eye_columns="t,x,y,z,qx,qy,qz,qw")
