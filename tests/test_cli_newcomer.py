"""``axxb-realign`` as a new user meets it: what the documentation shows is what the tool does.

- one ROS bag that holds both streams is named once (``BAG --hand-topic A --eye-topic B``),
  ``BAG --list`` works as ``--list BAG`` does, and the two-file form stays;
- errors about a bag name the command's flags (``--eye-topic``, ``--hand-frames``,
  ``--receive-time``, ``--list``), while the Python API's messages keep the keywords of
  ``read_bag_stream``; both spellings of a flag come from one table (``bags.BAG_FLAGS``);
- a batch manifest without a ``name`` column names its recordings after their hand files,
  uniquely, by the documented rule;
- a warning is printed once, on stderr: with stdout and stderr merged (``2>&1``) the
  cross-check's disagreement appears once, and the summary on stdout gives its figures;
- ``sample_data/STREAMS.md`` shows what its commands print, and the README's conventions
  table says where each quaternion order applies, as the code does.

The commands run in this process (``cli.main``), with stdout and stderr captured.
"""
from __future__ import annotations

import contextlib
import csv
import io
import json
import re
import shlex
from pathlib import Path

import numpy as np
import pytest

from axxb_cv import geometry as geo
from axxb_cv.association import PoseStream, _cli as cli, read_poses, write_poses
from axxb_cv.association import fleet
from axxb_cv.association._bags import BAG_FLAGS, BagError, bag_flag, read_bag_stream, with_flags
from axxb_cv.association.fleet import (DuplicateNameError, ManifestError, MissingColumnError, derive_names,
                                       read_manifest, run_batch)
from axxb_cv.errors import InvalidInputError

REPO = Path(__file__).resolve().parents[1]
SAMPLE = REPO / "sample_data"
HAND = SAMPLE / "hand_stream.csv"
EYE = SAMPLE / "eye_stream.csv"
TF_BAG = SAMPLE / "streams.bag"  # /tf: base_link -> tool0 (hand), camera_optical_frame -> target (eye)
TF_HAND = ("--hand-frames", "base_link,tool0")
TF_EYE = ("--eye-frames", "camera_optical_frame,target")
# The sample streams' clock offset (STREAMS.md): 1.234 s.
SAMPLE_DELTA = 1.234
# read_bag_stream's keywords as a Python caller spells them; none may reach a command-line user.
KEYWORD_SPELLING = re.compile(r"(?<![\w-])(topic|frames|use_receive_time|tf_topics|stamps_from)=|frames\[")


def _main(argv, capsys):
    """``(exit code, stdout, stderr)`` of ``axxb-realign ARGV`` run in this process."""
    code = cli.main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def _merged(argv):
    """``(exit code, output)`` of ``axxb-realign ARGV 2>&1``: stdout and stderr into one text."""
    sink = io.StringIO()
    with contextlib.redirect_stdout(sink), contextlib.redirect_stderr(sink):
        code = cli.main([str(a) for a in argv] + ["--no-progress"])
    return code, sink.getvalue()


def _error_line(err):
    lines = [ln for ln in err.splitlines() if ln.startswith("axxb-realign: error: ")]
    assert len(lines) == 1, err
    return lines[0]


# ----------------------------------------------------------------------------------
# a bag of pose topics, written here
# ----------------------------------------------------------------------------------
SPAN_S = 30.0  # seconds of the sample streams in the written bag


def _write_topics_bag(path):
    """An mcap bag of PoseStamped topics: ``/hand`` and ``/eye`` (the first 30 s of the sample
    streams) and ``/zero`` (5 messages whose header stamps were left at 0)."""
    pytest.importorskip("rosbags.highlevel", reason="reading ROS bags needs rosbags (the [ros] extra)")
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    T = store.types

    def message(ns, pose):
        q = geo.quat_from_matrix(pose[:3, :3])  # (w, x, y, z); ROS wants (x, y, z, w)
        p = pose[:3, 3]
        header = T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9),
                                          frame_id="base")
        return T["geometry_msgs/msg/PoseStamped"](header=header, pose=T["geometry_msgs/msg/Pose"](
            position=T["geometry_msgs/msg/Point"](x=p[0], y=p[1], z=p[2]),
            orientation=T["geometry_msgs/msg/Quaternion"](x=q[1], y=q[2], z=q[3], w=q[0])))

    records = []
    for topic, csv_path in (("/hand", HAND), ("/eye", EYE)):
        stream = read_poses(csv_path)
        keep = stream.t < stream.t[0] + SPAN_S
        # The sample's stamps are whole microseconds: exact in integer nanoseconds.
        for t, pose in zip(stream.t[keep], stream.T[keep]):
            ns = int(round(t * 1e6)) * 1000
            records.append((ns, topic, message(ns, pose)))
    first = min(r[0] for r in records)
    records += [(first + k * 10**8, "/zero", message(0, np.eye(4))) for k in range(5)]
    records.sort(key=lambda r: r[0])
    msgtype = "geometry_msgs/msg/PoseStamped"
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conns = {topic: writer.add_connection(topic, msgtype, typestore=store) for topic in ("/eye", "/hand", "/zero")}
        for ns, topic, msg in records:
            writer.write(conns[topic], ns, store.serialize_cdr(msg, msgtype))
    return path


@pytest.fixture(scope="module")
def topics_bag(tmp_path_factory):
    return _write_topics_bag(tmp_path_factory.mktemp("topics") / "session")


@pytest.fixture(scope="module")
def tf_bag():
    pytest.importorskip("rosbags.highlevel", reason="reading ROS bags needs rosbags (the [ros] extra)")
    return TF_BAG


# ----------------------------------------------------------------------------------
# 1. one bag, named once
# ----------------------------------------------------------------------------------
def _result(path):
    d = json.loads(Path(path).read_text(encoding="utf-8"))
    return {k: v for k, v in d.items() if k not in ("inputs", "outputs")}


def test_a_bag_named_once_gives_what_the_bag_named_twice_gives(tf_bag, tmp_path, capsys):
    once, twice = tmp_path / "once.json", tmp_path / "twice.json"
    code, out, err = _main([tf_bag, *TF_HAND, *TF_EYE, "--json", once], capsys)
    assert code == 0, err
    assert out.startswith(f"hand  {tf_bag}: ") and f"\neye   {tf_bag}: " in out
    code, _, err = _main([tf_bag, tf_bag, *TF_HAND, *TF_EYE, "--json", twice], capsys)
    assert code == 0, err
    assert _result(once) == _result(twice)
    assert abs(_result(once)["time_offset_s"] - SAMPLE_DELTA) < 2e-3


def test_a_bag_of_two_pose_topics_named_once(topics_bag, capsys, tmp_path):
    code, out, err = _main([topics_bag, "--hand-topic", "/hand", "--eye-topic", "/eye", "--json", tmp_path / "r.json"],
                           capsys)
    assert code == 0, err
    assert err == ""
    assert abs(_result(tmp_path / "r.json")["time_offset_s"] - SAMPLE_DELTA) < 2e-3


def test_list_after_the_bag_prints_what_list_before_it_prints(tf_bag, capsys):
    before = _main(["--list", tf_bag], capsys)
    after = _main([tf_bag, "--list"], capsys)
    assert before == after
    code, out, err = after
    assert code == 0 and err == ""
    assert "--hand-frames|--eye-frames PARENT,CHILD" in out
    assert out.rstrip().endswith(f"both streams from this bag: axxb-realign {tf_bag} --hand-frames PARENT,CHILD "
                                 "--eye-frames PARENT,CHILD")


def test_list_of_a_bag_of_pose_topics_names_the_topic_flags(topics_bag, capsys):
    code, out, err = _main([topics_bag, "--list"], capsys)
    assert code == 0, err
    assert "--hand-topic|--eye-topic /hand" in out and "--hand-topic|--eye-topic /eye" in out
    assert KEYWORD_SPELLING.search(out) is None, out


@pytest.mark.parametrize("argv, words", [
    (["{bag}"], ["the bag is read for both HAND and EYE; say which stream is which with --hand-topic TOPIC or "
                 "--hand-frames PARENT,CHILD and --eye-topic TOPIC or --eye-frames PARENT,CHILD",
                 "(axxb-realign --list {bag} shows"]),
    (["{bag}", "{bag}"], ["the bag is read for both HAND and EYE"]),
    (["{bag}", "--hand-topic", "/hand", "--eye-topic", "/hand"], ["HAND and EYE would be the same stream "
                                                                  "(/hand for both)"]),
    (["{hand}"], ["EYE is required: {hand} is not a ROS bag, and only a bag holds both streams"]),
    (["--list"], ["--list prints one bag: --list BAG or BAG --list"]),
    (["--list", "{bag}", "{bag}"], ["--list prints one bag: --list BAG or BAG --list, got {bag} and {bag}"]),
])
def test_a_wrong_call_with_one_bag_is_a_command_line_error(topics_bag, argv, words, capsys):
    names = {"bag": str(topics_bag), "hand": str(HAND)}
    code, out, err = _main([a.format(**names) for a in argv], capsys)
    assert code == 2 and out == ""
    assert err.startswith("usage: axxb-realign")
    line = _error_line(err)
    for w in words:
        assert w.format(**names) in line, line


# ----------------------------------------------------------------------------------
# 2. bag errors name flags on the command line, keywords in Python
# ----------------------------------------------------------------------------------
@pytest.mark.parametrize("which, argv, words", [
    ("topics", ["--hand-topic", "/hand"],
     ["which stream? the bag has 3 pose topics ('/eye', '/hand', '/zero'): pass one as --eye-topic "
      "(axxb-realign --list {bag} lists the bag's topics and tf frames)"]),
    ("topics", ["--hand-topic", "/hand", "--eye-topic", "/zero"],
     ["topic '/zero': all 5 messages have the stamp 0.0", "pass --receive-time to use the times the recorder"]),
    ("topics", ["--hand-topic", "/hand", "--eye-topic", "/eye", "--eye-frames", "a,b"],
     ["--eye-topic /eye and --eye-frames a,b: pass one"]),
    ("tf", ["--hand-frames", "base_link", *TF_EYE], ["--hand-frames base_link; expected PARENT,CHILD: two tf frame"]),
    ("tf", ["--hand-frames", "tool0,/tool0", *TF_EYE], ["--hand-frames tool0,/tool0 names one frame twice"]),
    ("tf", ["--hand-frames", "base_link,tool1", *TF_EYE],
     ["no frame 'tool1' (the child, the second name of --hand-frames) in the tf tree; nearest: 'tool0'"]),
    ("tf", [*TF_HAND, "--eye-frames", "camera,target"],
     ["no frame 'camera' (the parent, the first name of --eye-frames)"]),
    ("tf", ["--hand-topic", "/tf", *TF_EYE], ["topic '/tf' holds tf (tf2_msgs/msg/TFMessage); pass --hand-frames "
                                              "PARENT,CHILD to read"]),
])
def test_a_bag_error_names_the_flags(which, argv, words, topics_bag, tf_bag, tmp_path, capsys):
    bag = {"topics": topics_bag, "tf": tf_bag}[which]
    code, out, err = _main([bag, *argv, "--json", tmp_path / "r.json"], capsys)
    assert code == 2 and out == ""
    line = _error_line(err)
    for w in words:
        assert w.format(bag=bag) in line, line
    assert KEYWORD_SPELLING.search(err) is None, err
    assert not (tmp_path / "r.json").exists()


def test_the_python_api_keeps_the_keywords_and_with_flags_turns_them_into_flags(topics_bag, tf_bag):
    with pytest.raises(BagError) as info:
        read_bag_stream(topics_bag)
    err = info.value
    assert "pass one as topic= (list_bag(" in str(err) and "--" not in str(err)
    as_eye = with_flags(err, "eye")
    assert isinstance(as_eye, BagError) and (as_eye.path, as_eye.line) == (err.path, None)
    assert "pass one as --eye-topic (axxb-realign " in str(as_eye) and KEYWORD_SPELLING.search(str(as_eye)) is None
    with pytest.raises(InvalidInputError, match=r"frames=\('base_link',\); expected \(parent, child\)") as info:
        read_bag_stream(tf_bag, frames=("base_link",))
    assert str(with_flags(info.value, "hand")) == "--hand-frames base_link; expected PARENT,CHILD: two tf frame names"
    with pytest.raises(BagError, match="use_receive_time=True") as info:
        read_bag_stream(topics_bag, topic="/zero")
    assert "pass --receive-time" in str(with_flags(info.value, "eye"))


def test_an_error_without_keywords_is_left_as_it_is(tmp_path):
    pytest.importorskip("rosbags.highlevel")
    with pytest.raises(BagError, match="no such file or folder") as info:
        read_bag_stream(tmp_path / "absent.bag", topic="/pose")
    assert with_flags(info.value, "hand") is info.value
    plain = InvalidInputError("something else")
    assert with_flags(plain, "eye") is plain


def test_the_bag_flags_come_from_one_table():
    parser_flags = {s for action in cli.build_parser()._actions for s in action.option_strings}
    for stream in ("hand", "eye"):
        for keyword in ("topic", "frames"):
            assert bag_flag(keyword, stream) in parser_flags
            assert fleet.option_flag(f"{stream}_{keyword}") == bag_flag(keyword, stream)
    assert BAG_FLAGS["use_receive_time"] in parser_flags
    assert fleet.option_flag("receive_time") == bag_flag("use_receive_time", "eye") == "--receive-time"
    assert bag_flag("topic", "eye") == "--eye-topic"
    with pytest.raises(ValueError, match="expected 'hand' or 'eye'"):
        bag_flag("topic", "camera")


# ----------------------------------------------------------------------------------
# 3. manifests without a name column
# ----------------------------------------------------------------------------------
def _manifest(path, header, rows):
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(header)
        w.writerows(rows)
    return path


def test_without_names_recordings_are_named_after_their_hand_files(tmp_path):
    manifest = _manifest(tmp_path / "fleet.csv", ["hand", "eye", "method", "hand_frames", "eye_frames"], [
        ["day1/hand.csv", "day1/eye.csv", "", "", ""],           # line 2: stems repeat -> the folders
        ["day2/hand.csv", "day2/eye.csv", "", "", ""],           # line 3
        ["arm_01.csv", "cam_01.csv", "", "", ""],                # line 4: the same files twice -> stem_lineN
        ["arm_01.csv", "cam_01.csv", "tsai", "", ""],            # line 5
        ["rec.bag", "", "", "base_link,tool0", "camera,target"],  # line 6: one bag for both streams
    ])
    recs = read_manifest(manifest)
    assert [r.name for r in recs] == ["day1", "day2", "arm_01_line4", "arm_01_line5", "rec"]
    assert recs[4].eye == recs[4].hand == str(tmp_path / "rec.bag")
    assert recs[0].hand == str(tmp_path / "day1" / "hand.csv")


def test_names_of_a_name_column_are_kept(tmp_path):
    manifest = _manifest(tmp_path / "fleet.csv", ["name", "hand", "eye"],
                         [["first", "day1/hand.csv", "day1/eye.csv"], ["second", "day2/hand.csv", "day2/eye.csv"]])
    assert [r.name for r in read_manifest(manifest)] == ["first", "second"]


@pytest.mark.parametrize("header, rows, error, words", [
    (["name", "hand", "eye"], [["a", "h.csv", "e.csv"], ["", "h2.csv", "e2.csv"]], MissingColumnError,
     ":3: the name cell is empty (without a name column, every recording is named after its hand file)"),
    (["hand", "eye"], [["h.csv", ""]], MissingColumnError,
     ":2: the eye cell is empty (it may be only when hand is a ROS bag that holds both streams)"),
    (["name", "hand", "eye"], [["a", "h.csv", "e.csv"], ["A", "h2.csv", "e2.csv"]], DuplicateNameError,
     ":3: duplicate name 'A' (also on line 2"),
    (["hand", "eye", "hand_frames"], [["rec.bag", "", ""]], ManifestError,
     ":2: {folder}/rec.bag is read for both hand and eye the same way; the columns hand_topic or hand_frames and "
     "eye_topic or eye_frames (or the batch's defaults) must say which stream is which"),
])
def test_a_manifest_that_cannot_name_its_recordings_is_refused(header, rows, error, words, tmp_path):
    manifest = _manifest(tmp_path / "fleet.csv", header, rows)
    with pytest.raises(error) as info:
        read_manifest(manifest)
    assert str(info.value).startswith(f"{manifest}{words.format(folder=tmp_path)}"), str(info.value)


def test_derived_names_are_unique_and_follow_the_rule():
    rng = np.random.default_rng(20240605)
    folders, stems = ("a", "A", "b", "day1", ".cache"), ("hand", "Hand", "x", "x_line3", "run", ".hidden")
    for _ in range(300):
        n = int(rng.integers(1, 10))
        hands = [f"/data/{rng.choice(folders)}/{rng.choice(stems)}{rng.choice(['.csv', '.tum'])}" for _ in range(n)]
        lines = [int(v) for v in rng.choice(np.arange(2, 40), size=n, replace=False)]
        names = derive_names(hands, lines)
        assert len({m.casefold() for m in names}) == n, (hands, names)
        for hand, line, name in zip(hands, lines, names):
            stem = Path(hand).stem.lstrip(".")
            assert name in (stem, Path(hand).parent.name.lstrip("."), f"{stem}_line{line}"), (hand, name)
            assert name and not name.startswith(".")
        # A stem that no other recording's stem or folder repeats is the name.
        taken = [Path(h).stem.lstrip(".").casefold() for h in hands] + [Path(h).parent.name.lstrip(".").casefold()
                                                                         for h in hands]
        for hand, name in zip(hands, names):
            stem = Path(hand).stem.lstrip(".")
            if taken.count(stem.casefold()) == 1 and "_line" not in stem:
                assert name == stem, (hands, names)


def test_a_batch_without_names_writes_the_json_files_of_the_derived_names(tmp_path):
    manifest = _manifest(tmp_path / "fleet.csv", ["hand", "eye", "method"],
                         [[str(HAND), str(EYE), ""], [str(HAND), str(EYE), "tsai"]])
    report = run_batch(manifest, output_dir=tmp_path / "out", workers=0, progress=False)
    assert report.exit_code == 0, [r.error for r in report.results]
    assert [r.name for r in report.results] == ["hand_stream_line2", "hand_stream_line3"]
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["hand_stream_line2.json",
                                                                     "hand_stream_line3.json", "summary.csv"]
    with open(tmp_path / "out" / "summary.csv", newline="", encoding="utf-8") as fh:
        assert [row["name"] for row in csv.DictReader(fh)] == ["hand_stream_line2", "hand_stream_line3"]


# ----------------------------------------------------------------------------------
# 4. a warning once, on stderr
# ----------------------------------------------------------------------------------
def test_a_disagreeing_cross_check_is_warned_once_with_stdout_and_stderr_merged():
    code, text = _merged([HAND, EYE, "--eye-convention", "cam2target"])
    assert code == 0
    lines = text.splitlines()
    warnings_ = [k for k, ln in enumerate(lines) if ln.startswith("WARNING:")]
    assert len(warnings_) == 1, text
    warning = lines[warnings_[0]]
    assert warning.startswith("WARNING: cross-check DISAGREES: ") and "--eye-convention target2cam" in warning
    assert text.count("Likely causes") == 1 and text.count("Do not trust X") == 1
    # The summary's line gives the figures, and comes before the warning.
    summary = next(k for k, ln in enumerate(lines) if ln.startswith("cross-check  "))
    assert lines[summary].startswith("cross-check  DISAGREES: the batch method found no X; paired angles r = ")
    assert "X residual 30 deg RMS" in lines[summary] and "on stderr" in lines[summary]
    assert summary < warnings_[0]


def test_the_warning_is_on_stderr_and_the_figures_on_stdout(capsys):
    code, out, err = _main([HAND, EYE, "--eye-convention", "cam2target", "--no-progress"], capsys)
    assert code == 0
    assert "WARNING" not in out and "Likely causes" not in out and "cross-check  DISAGREES: " in out
    assert [ln for ln in err.splitlines() if ln.strip()] == [ln for ln in err.splitlines()
                                                           if ln.startswith("WARNING: cross-check DISAGREES: ")]
    assert len(err.splitlines()) == 1


def test_swapped_files_are_warned_once_with_stdout_and_stderr_merged():
    code, text = _merged([EYE, HAND])
    assert code == 0
    assert text.count("probably swapped") == 1
    assert [ln for ln in text.splitlines() if ln.startswith("WARNING:")] == \
        [ln for ln in text.splitlines() if "probably swapped" in ln]


def test_a_run_without_warnings_prints_none():
    code, text = _merged([HAND, EYE])
    assert code == 0
    assert "WARNING" not in text and "warning:" not in text
    assert "cross-check  AGREE: " in text


# ----------------------------------------------------------------------------------
# 5. the documentation shows what the tool does
# ----------------------------------------------------------------------------------
def _fenced_blocks(text):
    """``[(info, body)]`` of the fenced blocks of a Markdown text, in order."""
    blocks, info, body = [], None, []
    for line in text.splitlines():
        if line.startswith("```"):
            if info is None:
                info, body = line[3:].strip(), []
            else:
                blocks.append((info, "\n".join(body)))
                info = None
        elif info is not None:
            body.append(line)
    assert info is None, "a fenced block is not closed"
    return blocks


def _documented_runs(path):
    """``[(command, output)]``: each ``bash`` block of one ``axxb-realign`` command followed by an untagged block."""
    blocks = _fenced_blocks(path.read_text(encoding="utf-8"))
    runs = []
    for (info, body), (next_info, next_body) in zip(blocks, blocks[1:]):
        commands = [c for c in body.replace("\\\n", " ").splitlines() if c.strip() and not c.lstrip().startswith("#")]
        if info == "bash" and next_info == "" and len(commands) == 1 and commands[0].startswith("axxb-realign "):
            runs.append((commands[0], next_body))
    return runs


STREAMS_MD = SAMPLE / "STREAMS.md"
STREAMS_RUNS = _documented_runs(STREAMS_MD)


def test_streams_md_documents_its_commands_with_their_output():
    commands = [c for c, _ in STREAMS_RUNS]
    assert "axxb-realign sample_data/hand_stream.csv sample_data/eye_stream.csv" in commands
    assert "axxb-realign sample_data/streams.bag --list" in commands
    assert any(c.startswith("axxb-realign sample_data/streams.bag --hand-frames") for c in commands)


@pytest.mark.parametrize("command, shown", STREAMS_RUNS, ids=[c for c, _ in STREAMS_RUNS])
def test_a_command_of_streams_md_prints_what_it_shows(command, shown, capsys, monkeypatch):
    if ".bag" in command:
        pytest.importorskip("rosbags.highlevel", reason="reading ROS bags needs rosbags (the [ros] extra)")
    monkeypatch.chdir(REPO)  # "From the repository root"
    code, out, err = _main(shlex.split(command, comments=True)[1:], capsys)
    assert code == 0 and err == "", err
    # Line by line, exactly: no line of this output holds a wall-clock time.
    assert out.rstrip("\n").splitlines() == shown.splitlines()


def _readme_conventions():
    """The rows of the README's conventions table, ``{what: convention}``."""
    text = (REPO / "README.md").read_text(encoding="utf-8")
    section = text.split("## Conventions", 1)[1].split("\n## ", 1)[0]
    rows = {}
    for line in section.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if line.startswith("| ") and len(cells) >= 2 and not set(cells[0]) <= set("-"):
            rows[cells[0]] = "|".join(cells[1:])
    return rows


def test_the_readme_says_where_each_quaternion_order_applies_as_the_code_does(tmp_path):
    rows = _readme_conventions()
    python, files = rows["quaternions in Python"], rows["quaternions in files"]
    assert python.startswith("scalar first `(w, x, y, z)`") and "`axxb_cv.geometry`" in python
    assert files.startswith("scalar last `qx, qy, qz, qw`") and "CSV and TUM" in files
    assert not any(k == "quaternions" for k in rows)  # no row claiming one order for everything
    # The code: 60 deg about x is (cos 30, sin 30, 0, 0) scalar first in Python ...
    R = geo.so3_exp(np.array([np.pi / 3, 0.0, 0.0]))
    np.testing.assert_allclose(geo.quat_from_matrix(R), [np.sqrt(3) / 2, 0.5, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(geo.matrix_from_quat(np.array([np.sqrt(3) / 2, 0.5, 0.0, 0.0])), R, atol=1e-12)
    pose = geo.make_transform(R[None], np.array([[1.0, 2.0, 3.0]]))
    stream = PoseStream(np.array([0.0, 1.0]), np.concatenate([pose, pose]))
    np.testing.assert_allclose(stream.quaternions[0], [np.sqrt(3) / 2, 0.5, 0.0, 0.0], atol=1e-12)
    # ... and scalar last in both file formats, read back as written.
    for fmt in ("csv", "tum"):
        path = tmp_path / f"poses.{fmt}"
        write_poses(path, stream, format=fmt)
        data = [ln for ln in path.read_text(encoding="utf-8").splitlines()
                if ln.strip() and not ln.startswith("#") and ln[0].isdigit()]
        values = [float(v) for v in re.split(r"[,\s]+", data[0].strip())]
        np.testing.assert_allclose(values[4:], [0.5, 0.0, 0.0, np.sqrt(3) / 2], atol=1e-12)
        np.testing.assert_allclose(read_poses(path, format=fmt).T, stream.T, atol=1e-12)
    assert "t,x,y,z,qx,qy,qz,qw" in (tmp_path / "poses.csv").read_text(encoding="utf-8")
