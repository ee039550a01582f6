"""Pose streams from ROS bags (``axxb_cv.association._bags``).

Bags of the three formats (ROS 1 ``.bag``, ROS 2 sqlite3, ROS 2 mcap) are written here with
rosbags' own writers from simulated streams, as tf (a moving hand link, static links down to
a camera's optical frame, a moving target link, a second tree) and as pose topics of every
readable type; reading them must give the source's times and poses back, and composing or
interpolating along the tf tree must give what the source streams give.  Every error a user
meets has a bag that provokes it, and its message must name the bag, the topic or frame
and the nearest names.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from axxb_cv import geometry as geo
from axxb_cv.errors import InvalidInputError
from axxb_cv.streams import PoseStream
from axxb_cv.synthetic import simulate_streams

rosbags = pytest.importorskip("rosbags.highlevel", reason="reading ROS bags needs rosbags (the [ros] extra)")

from rosbags.rosbag1 import Writer as Writer1  # noqa: E402
from rosbags.rosbag2 import StoragePlugin, Writer as Writer2  # noqa: E402
from rosbags.typesys import Stores, get_types_from_msg, get_typestore  # noqa: E402

from axxb_cv.association import _bags as bags  # noqa: E402
from axxb_cv.association._bags import BagError, BagWarning, list_bag, read_bag_stream  # noqa: E402
from axxb_cv.association._io import PoseFileError  # noqa: E402

FORMATS = ("ros1", "sqlite3", "mcap")
NS = 1_000_000_000
#: Record time minus stamp: the recorder gets each message this long after it was stamped.
LATENCY_NS = 3_000_000
#: Poses go through the bag as the same float64 numbers; only quaternion -> matrix rounds.
EXACT = 1e-12

TS2 = get_typestore(Stores.ROS2_HUMBLE)
TS1 = get_typestore(Stores.ROS1_NOETIC)
# ROS 1 bags name tf2's message as ROS 2 does, but Noetic's store of rosbags lacks it.
TS1.register(get_types_from_msg("geometry_msgs/TransformStamped[] transforms", "tf2_msgs/msg/TFMessage"))


# ----------------------------------------------------------------------------------
# writing bags
# ----------------------------------------------------------------------------------
def _ns(t):
    """Integer nanoseconds of float seconds, as a ROS driver stamps them."""
    t = np.asarray(t, dtype=np.float64)
    sec = np.floor(t)
    return sec.astype(np.int64) * NS + np.round((t - sec) * 1e9).astype(np.int64)


class _Msgs:
    """Builds messages of one ROS version's types."""

    def __init__(self, ros1):
        self.ros1 = ros1
        self.ts = TS1 if ros1 else TS2
        self.T = self.ts.types

    def header(self, ns, frame):
        stamp = self.T["builtin_interfaces/msg/Time"](sec=int(ns // NS), nanosec=int(ns % NS))
        if self.ros1:
            return self.T["std_msgs/msg/Header"](seq=0, stamp=stamp, frame_id=frame)
        return self.T["std_msgs/msg/Header"](stamp=stamp, frame_id=frame)

    def _pq(self, T):
        q = geo.quat_from_matrix(T[:3, :3])  # (w, x, y, z)
        return T[:3, 3], (q[1], q[2], q[3], q[0])

    def pose(self, T):
        p, q = self._pq(T)
        return self.T["geometry_msgs/msg/Pose"](
            position=self.T["geometry_msgs/msg/Point"](x=p[0], y=p[1], z=p[2]),
            orientation=self.T["geometry_msgs/msg/Quaternion"](x=q[0], y=q[1], z=q[2], w=q[3]))

    def transform(self, T):
        p, q = self._pq(T)
        return self.T["geometry_msgs/msg/Transform"](
            translation=self.T["geometry_msgs/msg/Vector3"](x=p[0], y=p[1], z=p[2]),
            rotation=self.T["geometry_msgs/msg/Quaternion"](x=q[0], y=q[1], z=q[2], w=q[3]))

    def transform_stamped(self, ns, parent, child, T):
        return self.T["geometry_msgs/msg/TransformStamped"](header=self.header(ns, parent), child_frame_id=child,
                                                             transform=self.transform(T))

    def make(self, msgtype, ns, frame, T, child="body"):
        """A message of ``msgtype`` stamped ``ns`` holding the pose ``T``."""
        if msgtype == "geometry_msgs/msg/PoseStamped":
            return self.T[msgtype](header=self.header(ns, frame), pose=self.pose(T))
        cov = self.T["geometry_msgs/msg/PoseWithCovariance"](pose=self.pose(T), covariance=np.arange(36.0))
        if msgtype == "geometry_msgs/msg/PoseWithCovarianceStamped":
            return self.T[msgtype](header=self.header(ns, frame), pose=cov)
        if msgtype == "geometry_msgs/msg/TransformStamped":
            return self.transform_stamped(ns, frame, child, T)
        if msgtype == "nav_msgs/msg/Odometry":
            v = self.T["geometry_msgs/msg/Vector3"](x=1.0, y=2.0, z=3.0)
            twist = self.T["geometry_msgs/msg/TwistWithCovariance"](
                twist=self.T["geometry_msgs/msg/Twist"](linear=v, angular=v), covariance=np.zeros(36))
            return self.T[msgtype](header=self.header(ns, frame), child_frame_id=child, pose=cov, twist=twist)
        raise AssertionError(msgtype)

    def tf(self, transforms):
        return self.T["tf2_msgs/msg/TFMessage"](transforms=transforms)


def write_bag(path, fmt, messages, empty_topics=()):
    """A bag of ``messages`` ``(topic, msgtype, record ns, message)`` written by rosbags; its path.

    ROS 2 bags are folders; ``empty_topics`` ``(topic, msgtype)`` get a connection and no message.
    """
    ros1 = fmt == "ros1"
    ts = TS1 if ros1 else TS2
    path = Path(path)
    if ros1:
        path = path.with_suffix(".bag")
        writer = Writer1(path)
    else:
        writer = Writer2(path, version=9, storage_plugin=StoragePlugin.MCAP if fmt == "mcap" else
                         StoragePlugin.SQLITE3)
    serialize = ts.serialize_ros1 if ros1 else ts.serialize_cdr
    with writer:
        conns = {}
        for topic, msgtype in list(empty_topics) + sorted({(m[0], m[1]) for m in messages}):
            conns[topic] = writer.add_connection(topic, msgtype, typestore=ts)
        for topic, msgtype, ns, msg in sorted(messages, key=lambda m: m[2]):
            writer.write(conns[topic], int(ns), serialize(msg, msgtype))
    return path


def _quantised(stream, name):
    """The stream with times on whole microseconds (exactly what a bag gives back)."""
    return PoseStream(np.round(stream.t * 1e6) / 1e6, stream.T, name=name)


def _transform(rotvec, p):
    return geo.make_transform(geo.so3_exp(np.asarray(rotvec, dtype=float)), np.asarray(p, dtype=float))


class Scene:
    """The streams and fixed transforms a bag is written from.

    tf tree::

        world --static--> base_link --/tf 100 Hz--> tool0 --static--> camera --static--> camera_optical_frame
                          base_link --/tf (same messages)--> elbow            camera_optical_frame --/tf 30 Hz--> target
                                                         tool0 --static--> tcp
        map --/tf 10 Hz--> odom                                           (a second tree)

    ``hand`` is ``T_tool02base_link`` (gripper2base), ``eye`` ``T_target2camera_optical_frame``
    (target2cam); ``X`` = ``T_camera_optical_frame2tool0`` (cam2gripper).
    """

    def __init__(self, origin=100.0, duration=3.0):
        self._messages = {}
        hand, eye, truth = simulate_streams(duration, hand_rate=100.0, eye_rate=30.0, gap_duration=0.0,
                                            hand_time_origin=origin, random_state=11)
        self.hand = _quantised(hand, "hand")
        self.eye = _quantised(eye, "eye")
        self.X = truth.X
        self.optical = _transform([-1.2, 1.2, -1.2], [0.0, 0.0, 0.0])      # T_optical2camera
        self.camera = self.X @ geo.se3_inverse(self.optical)               # T_camera2tool0
        self.world = _transform([0.0, 0.0, 0.3], [1.0, 2.0, 0.0])          # T_base_link2world
        self.tcp = _transform([0.0, 0.0, 0.0], [0.0, 0.0, 0.15])           # T_tcp2tool0
        self.elbow = PoseStream(self.hand.t, self.hand.T @ _transform([0.1, 0.2, 0.3], [0.0, 0.1, 0.0]))
        t_odom = origin + np.arange(0.0, duration, 0.1)
        self.odom = PoseStream(t_odom, np.stack([_transform([0, 0, 0.1 * k], [0.2 * k, 0, 0])
                                                 for k in range(len(t_odom))]))

    def messages(self, ros1):
        """``(topic, msgtype, record ns, message)`` of the whole scene (built once per ROS version)."""
        if ros1 not in self._messages:
            self._messages[ros1] = self._build(ros1)
        return self._messages[ros1]

    def _build(self, ros1):
        m = _Msgs(ros1)
        out = []
        hand_ns, eye_ns = _ns(self.hand.t), _ns(self.eye.t)
        t0 = int(hand_ns[0]) - NS // 10
        static = [m.transform_stamped(t0, "world", "base_link", self.world),
                  m.transform_stamped(t0, "tool0", "camera", self.camera),
                  m.transform_stamped(t0, "camera", "camera_optical_frame", self.optical),
                  m.transform_stamped(t0, "tool0", "tcp", self.tcp)]
        out.append(("/tf_static", "tf2_msgs/msg/TFMessage", t0, m.tf(static)))
        for k, ns in enumerate(hand_ns):
            tf = m.tf([m.transform_stamped(ns, "base_link", "tool0", self.hand.T[k]),
                       m.transform_stamped(ns, "/base_link", "elbow", self.elbow.T[k])])  # a ROS 1 style slash
            out.append(("/tf", "tf2_msgs/msg/TFMessage", ns + LATENCY_NS, tf))
            out.append(("/hand/pose", "geometry_msgs/msg/PoseStamped", ns + LATENCY_NS,
                        m.make("geometry_msgs/msg/PoseStamped", ns, "base_link", self.hand.T[k])))
            out.append(("/hand/transform", "geometry_msgs/msg/TransformStamped", ns + LATENCY_NS,
                        m.make("geometry_msgs/msg/TransformStamped", ns, "base_link", self.hand.T[k], "tool0")))
        for k, ns in enumerate(eye_ns):
            out.append(("/tf", "tf2_msgs/msg/TFMessage", ns + LATENCY_NS,
                        m.tf([m.transform_stamped(ns, "camera_optical_frame", "target", self.eye.T[k])])))
            out.append(("/eye/pose", "geometry_msgs/msg/PoseStamped", ns + LATENCY_NS,
                        m.make("geometry_msgs/msg/PoseStamped", ns, "camera_optical_frame", self.eye.T[k])))
            out.append(("/eye/pose_cov", "geometry_msgs/msg/PoseWithCovarianceStamped", ns + LATENCY_NS,
                        m.make("geometry_msgs/msg/PoseWithCovarianceStamped", ns, "camera_optical_frame",
                               self.eye.T[k])))
        for k, ns in enumerate(_ns(self.odom.t)):
            out.append(("/tf", "tf2_msgs/msg/TFMessage", ns + LATENCY_NS,
                        m.tf([m.transform_stamped(ns, "map", "odom", self.odom.T[k])])))
            out.append(("/odom", "nav_msgs/msg/Odometry", ns + LATENCY_NS,
                        m.make("nav_msgs/msg/Odometry", ns, "odom", self.odom.T[k], "base_footprint")))
        for k in range(3):
            out.append(("/status", "std_msgs/msg/String", t0 + k * NS, m.T["std_msgs/msg/String"](data="ok")))
        return out


@pytest.fixture(scope="module")
def scene():
    return Scene()


@pytest.fixture(scope="module", params=FORMATS)
def bag(request, scene, tmp_path_factory):
    """``(format, path)`` of the scene's bag in each format."""
    fmt = request.param
    path = write_bag(tmp_path_factory.mktemp(fmt) / "session", fmt, scene.messages(fmt == "ros1"),
                     empty_topics=[("/empty", "geometry_msgs/msg/PoseStamped")])
    return fmt, path


def _assert_same(stream, t, T, atol=EXACT):
    np.testing.assert_allclose(stream.t, t, rtol=0, atol=1e-9)
    np.testing.assert_allclose(stream.T, T, rtol=0, atol=atol)


# ----------------------------------------------------------------------------------
# reading back
# ----------------------------------------------------------------------------------
class TestReadBack:
    @pytest.mark.parametrize("topic, source", [("/hand/pose", "hand"), ("/hand/transform", "hand"),
                                               ("/eye/pose", "eye"), ("/eye/pose_cov", "eye"), ("/odom", "odom")])
    def test_pose_topics_give_the_source(self, bag, scene, topic, source):
        _, path = bag
        src = getattr(scene, source)
        s = read_bag_stream(path, topic=topic)
        _assert_same(s, src.t, src.T)
        assert topic in s.name

    def test_tf_links_give_the_source(self, bag, scene):
        _, path = bag
        _assert_same(read_bag_stream(path, frames=("base_link", "tool0")), scene.hand.t, scene.hand.T)
        _assert_same(read_bag_stream(path, frames=("/camera_optical_frame", "target")), scene.eye.t, scene.eye.T)
        # A link carried in the same messages as another, its parent written "/base_link".
        _assert_same(read_bag_stream(path, frames=("base_link", "elbow")), scene.elbow.t, scene.elbow.T)

    def test_tf_chain_of_static_and_moving_links(self, bag, scene):
        _, path = bag
        # world -> base_link (static) -> tool0 (moving): sampled at the hand's stamps.
        _assert_same(read_bag_stream(path, frames=("world", "tool0")), scene.hand.t, scene.world @ scene.hand.T)
        # camera_optical_frame up to tool0 through two static links: X itself, at every hand stamp.
        s = read_bag_stream(path, frames=("tool0", "target"))
        _assert_same(s, scene.eye.t, scene.X @ scene.eye.T)

    def test_frames_below_a_common_ancestor(self, bag, scene):
        _, path = bag
        # target -> optical -> camera -> tool0 <- tcp: the common ancestor is tool0.
        s = read_bag_stream(path, frames=("target", "tcp"))
        _assert_same(s, scene.eye.t, geo.se3_inverse(scene.X @ scene.eye.T) @ scene.tcp)
        # Upwards only: the inverse of a link.
        s = read_bag_stream(path, frames=("tool0", "base_link"))
        _assert_same(s, scene.hand.t, geo.se3_inverse(scene.hand.T))

    def test_two_moving_links_interpolate_the_slower_at_the_faster_stamps(self, bag, scene):
        _, path = bag
        s = read_bag_stream(path, frames=("base_link", "target"))
        # At the hand's (100 Hz) stamps inside the eye's span; the eye link interpolated there.
        inside = (scene.hand.t >= scene.eye.t[0]) & (scene.hand.t <= scene.eye.t[-1])
        t = scene.hand.t[inside]
        eye_T, ok = scene.eye.interpolate(t)
        t, eye_T, hand_T = t[ok], eye_T[ok], scene.hand.T[inside][ok]
        assert ok.mean() > 0.95 and len(s) == len(t)
        _assert_same(s, t, hand_T @ scene.X @ eye_T, atol=1e-9)
        # And at the eye's stamps on request: the hand link interpolated instead.
        s = read_bag_stream(path, frames=("base_link", "target"), stamps_from="target")
        hand_T, ok = scene.hand.interpolate(scene.eye.t)
        _assert_same(s, scene.eye.t[ok], hand_T[ok] @ scene.X @ scene.eye.T[ok], atol=1e-9)
        # The interpolation is SLERP + linear: check one sample by hand with scipy.
        from scipy.spatial.transform import Rotation, Slerp
        k = np.searchsorted(scene.hand.t, scene.eye.t[5]) - 1
        u = (scene.eye.t[5] - scene.hand.t[k]) / (scene.hand.t[k + 1] - scene.hand.t[k])
        R = Slerp([0.0, 1.0], Rotation.from_matrix(scene.hand.T[k:k + 2, :3, :3]))([u]).as_matrix()[0]
        p = (1 - u) * scene.hand.T[k, :3, 3] + u * scene.hand.T[k + 1, :3, 3]
        np.testing.assert_allclose(hand_T[5], geo.make_transform(R, p), atol=1e-12)

    def test_receive_times_on_request(self, bag, scene):
        _, path = bag
        for kwargs in ({"topic": "/eye/pose"}, {"frames": ("camera_optical_frame", "target")}):
            s = read_bag_stream(path, use_receive_time=True, **kwargs)
            np.testing.assert_allclose(s.t, scene.eye.t + LATENCY_NS * 1e-9, rtol=0, atol=1e-9)

    def test_mcap_and_db3_files_read_on_their_own(self, bag, scene):
        fmt, path = bag
        if fmt == "ros1":
            pytest.skip("a ROS 1 bag is one file already")
        (inner,) = [p for p in path.iterdir() if p.suffix in (".mcap", ".db3")]
        _assert_same(read_bag_stream(inner, topic="eye/pose"), scene.eye.t, scene.eye.T)  # no leading slash

    def test_the_numpy_decoders_agree_with_rosbags(self, bag):
        _, path = bag
        with bags._opened(path) as b:
            for topic in ("/hand/pose", "/hand/transform", "/eye/pose_cov", "/odom"):
                fast = bags._read_pose_topic(b, topic, False, None, None)
                slow = bags._read_pose_topic(b, topic, False, None, None, decode=False)
                np.testing.assert_array_equal(fast.t, slow.t)
                np.testing.assert_array_equal(fast.T, slow.T)
            for frames in (("base_link", "target"), ("world", "tcp")):
                fast = bags._read_tf_stream(b, frames, None, False, bags.TF_TOPICS, None, None)
                slow = bags._read_tf_stream(b, frames, None, False, bags.TF_TOPICS, None, None, decode=False)
                np.testing.assert_array_equal(fast.t, slow.t)
                np.testing.assert_array_equal(fast.T, slow.T)

    def test_epoch_stamps_keep_float64_resolution(self, tmp_path):
        scene = Scene(origin=1_718_000_000.0, duration=1.0)
        path = write_bag(tmp_path / "epoch", "mcap", scene.messages(False))
        s = read_bag_stream(path, topic="/hand/pose")
        # sec + nanosec * 1e-9 is the float64 nearest the stamp: within half a spacing of it.
        assert np.all(np.abs(s.t - scene.hand.t) <= np.spacing(scene.hand.t))
        np.testing.assert_allclose(s.T, scene.hand.T, rtol=0, atol=EXACT)


class TestListBag:
    def test_topics_frames_and_table(self, bag, scene):
        fmt, path = bag
        summary = list_bag(path)
        assert summary.kind == {"ros1": "ROS 1", "sqlite3": "ROS 2 (sqlite3)", "mcap": "ROS 2 (mcap)"}[fmt]
        topics = {t.name: t for t in summary.topics}
        assert topics["/eye/pose"].count == len(scene.eye) and topics["/eye/pose"].reads_as == "pose"
        assert topics["/tf"].reads_as == "tf" and topics["/status"].reads_as == ""
        assert topics["/hand/pose"].rate_hz == pytest.approx(scene.hand.rate, rel=0.1)
        assert topics["/empty"].count == 0 and topics["/empty"].rate_hz is None
        assert set(summary.pose_topics) == {"/hand/pose", "/hand/transform", "/eye/pose", "/eye/pose_cov", "/odom"}
        links = {f.frame: f for f in summary.frames}
        assert links["tool0"].parent == "base_link" and not links["tool0"].static
        assert links["tool0"].count == len(scene.hand) and links["tool0"].rate_hz == pytest.approx(scene.hand.rate,
                                                                                                    rel=0.1)
        assert links["camera"].static and links["camera"].parent == "tool0"
        assert links["elbow"].parent == "base_link"  # the leading slash dropped
        assert set(summary.roots) == {"world", "map"}
        assert links["target"].depth == 5
        text = str(summary)
        assert str(path) in text and "geometry_msgs/msg/PoseStamped" in text and "topic='/eye/pose'" in text
        lines = text.splitlines()
        # The tree is indented by depth under its root.
        target_line = next(ln for ln in lines if ln.strip().startswith("target "))
        assert target_line.startswith("  " + "  " * 5 + "target")
        assert any(ln.split()[:2] == ["map", "(root)"] for ln in lines)


# ----------------------------------------------------------------------------------
# order of stamps
# ----------------------------------------------------------------------------------
def _eye_bag(tmp_path, scene, stamps_ns, name="eye"):
    m = _Msgs(False)
    msgs = [("/eye/pose", "geometry_msgs/msg/PoseStamped", int(_ns(scene.eye.t[0])) + k * 1000,
             m.make("geometry_msgs/msg/PoseStamped", int(ns), "camera", scene.eye.T[j]))
            for k, (j, ns) in enumerate(stamps_ns)]
    return write_bag(tmp_path / name, "mcap", msgs)


class TestStampOrder:
    def test_jitter_is_sorted_with_a_warning(self, tmp_path, scene):
        ns = _ns(scene.eye.t)
        order = np.arange(len(ns))
        order[[10, 11]] = order[[11, 10]]
        order[[40, 41]] = order[[41, 40]]  # frames recorded in the wrong order
        path = _eye_bag(tmp_path, scene, [(j, ns[j]) for j in order])
        with pytest.warns(BagWarning, match=r"topic '/eye/pose': 2 timestamps out of order, .*sorted"):
            s = read_bag_stream(path, topic="/eye/pose")
        _assert_same(s, scene.eye.t, scene.eye.T)

    def test_repeated_stamps_are_dropped_with_a_warning(self, tmp_path, scene):
        ns = _ns(scene.eye.t)
        rows = [(j, ns[j]) for j in range(len(ns))]
        rows.insert(21, (20, ns[20]))           # the same message twice
        rows.insert(33, (31, ns[29]))           # another pose, late, with a repeated stamp
        path = _eye_bag(tmp_path, scene, rows)
        with pytest.warns(BagWarning) as record:
            s = read_bag_stream(path, topic="/eye/pose")
        texts = [str(w.message) for w in record]
        assert any("2 repeated timestamps dropped (1 of them with a pose different" in m for m in texts), texts
        assert any("1 timestamp out of order" in m for m in texts), texts
        _assert_same(s, scene.eye.t, scene.eye.T)

    def test_a_stamp_far_back_is_refused(self, tmp_path, scene):
        ns = _ns(scene.eye.t)
        rows = [(j, ns[j]) for j in range(len(ns))] + [(0, ns[3])]   # 3 frames back, at the end
        path = _eye_bag(tmp_path, scene, rows)
        with pytest.raises(BagError, match=r"topic '/eye/pose': message \d+ \(from 0, in record order\): timestamp .* median sample periods"
                                           r".*concatenated or corrupted") as info:
            read_bag_stream(path, topic="/eye/pose")
        assert info.value.topic == "/eye/pose"

    def test_unset_stamps_suggest_the_receive_times(self, tmp_path, scene):
        path = _eye_bag(tmp_path, scene, [(j, 0) for j in range(5)])
        with pytest.raises(BagError, match=r"all 5 messages have the stamp 0.0.*use_receive_time=True"):
            read_bag_stream(path, topic="/eye/pose")
        assert len(read_bag_stream(path, topic="/eye/pose", use_receive_time=True)) == 5


# ----------------------------------------------------------------------------------
# errors
# ----------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def mcap_bag(scene, tmp_path_factory):
    return write_bag(tmp_path_factory.mktemp("errors") / "session", "mcap", scene.messages(False),
                     empty_topics=[("/empty", "geometry_msgs/msg/PoseStamped")])


class TestErrors:
    def _raises(self, path, match, **kwargs):
        with pytest.raises(BagError, match=match) as info:
            read_bag_stream(path, **kwargs)
        err = info.value
        assert isinstance(err, InvalidInputError) and isinstance(err, PoseFileError)
        assert str(err).startswith(f"{path}: ") and err.path == str(path) and err.line is None
        return err

    def test_missing_topic_names_the_nearest(self, mcap_bag):
        err = self._raises(mcap_bag, r"no topic '/eye/pos' in the bag; nearest: '/eye/pose'", topic="/eye/pos")
        assert err.topic == "/eye/pos"

    def test_a_type_without_pose(self, mcap_bag):
        self._raises(mcap_bag, r"topic '/status' has the type std_msgs/msg/String, which holds no pose; readable "
                               r"types are geometry_msgs/PoseStamped.*", topic="/status")

    def test_a_tf_topic_needs_frames(self, mcap_bag):
        self._raises(mcap_bag, r"topic '/tf' holds tf .*pass frames=\(parent, child\)", topic="/tf")

    def test_an_empty_topic(self, mcap_bag):
        self._raises(mcap_bag, r"topic '/empty' \(geometry_msgs/msg/PoseStamped\) has no messages", topic="/empty")

    def test_no_topic_among_several(self, mcap_bag):
        self._raises(mcap_bag, r"which stream\? the bag has 5 pose topics .* pass one as topic= or frames=")

    def test_missing_frame_names_the_nearest(self, mcap_bag):
        err = self._raises(mcap_bag, r"no frame 'tool1' \(the child, frames\[1\]\) in the tf tree; nearest: 'tool0'",
                           frames=("base_link", "tool1"))
        assert err.frame == "tool1"

    def test_frames_in_separate_trees_name_both_trees(self, mcap_bag):
        err = self._raises(mcap_bag, r"frames 'base_link' and 'odom' are not connected in the tf data: 'base_link' "
                                     r"is in the tree of 'world' \(8 frames: .*\), 'odom' in the tree of 'map' "
                                     r"\(2 frames: 'map', 'odom'\)", frames=("base_link", "odom"))
        assert err.frame == "odom"

    def test_a_static_chain_is_no_stream(self, mcap_bag):
        self._raises(mcap_bag, r"every link between 'tool0' and 'camera_optical_frame' \('tool0' -> 'camera' -> "
                               r"'camera_optical_frame'\) is static", frames=("tool0", "camera_optical_frame"))

    def test_a_topic_that_changes_frames(self, tmp_path, scene):
        m = _Msgs(False)
        msgs = [("/pose", "geometry_msgs/msg/PoseStamped", k * NS // 10,
                 m.make("geometry_msgs/msg/PoseStamped", k * NS // 10, "camera" if k < 8 else "map", np.eye(4)))
                for k in range(10)]
        path = write_bag(tmp_path / "frames", "mcap", msgs)
        err = self._raises(path, r"topic '/pose' mixes poses in different frames: 'camera' \(8 messages\), 'map' "
                                 r"\(2 messages\)", topic="/pose")
        assert err.topic == "/pose"

    def test_a_frame_with_two_parents(self, tmp_path):
        m = _Msgs(False)
        msgs = [("/tf", "tf2_msgs/msg/TFMessage", k * NS // 10,
                 m.tf([m.transform_stamped(k * NS // 10, "odom" if k % 2 else "map", "base_link", np.eye(4))]))
                for k in range(10)]
        path = write_bag(tmp_path / "parents", "mcap", msgs)
        self._raises(path, r"frame 'base_link' has 2 parents in the tf data: 'map' \(5 messages on /tf\), 'odom' "
                           r"\(5 messages on /tf\); tf needs a tree", frames=("map", "base_link"))

    def test_no_tf_topic(self, mcap_bag):
        self._raises(mcap_bag, r"no tf topic '/robot/tf' in the bag; its tf topics are '/tf', '/tf_static': pass "
                               r"tf_topics=", frames=("base_link", "tool0"), tf_topics="/robot/tf")

    def test_bad_arguments(self, mcap_bag):
        with pytest.raises(InvalidInputError, match="pass one"):
            read_bag_stream(mcap_bag, topic="/eye/pose", frames=("a", "b"))
        with pytest.raises(InvalidInputError, match="two tf frame names"):
            read_bag_stream(mcap_bag, frames="base_link")
        with pytest.raises(InvalidInputError, match="names one frame twice"):
            read_bag_stream(mcap_bag, frames=("tool0", "/tool0"))
        with pytest.raises(InvalidInputError, match=r"stamps_from='camera' is not the child frame of a moving link "
                                                    r".*'tool0' \('base_link' -> 'tool0', \d+(\.\d+)? Hz\)"):
            read_bag_stream(mcap_bag, frames=("base_link", "target"), stamps_from="camera")

    @pytest.mark.parametrize("fmt", FORMATS)
    def test_truncated_bags(self, tmp_path, scene, fmt):
        path = write_bag(tmp_path / "cut", fmt, scene.messages(fmt == "ros1"))
        files = [path] if path.is_file() else [p for p in path.iterdir() if p.suffix in (".mcap", ".db3")]
        for f in files:
            with open(f, "r+b") as fh:
                fh.truncate(f.stat().st_size * 2 // 3)
        self._raises(path, r"truncated or corrupt", topic="/eye/pose")
        with pytest.raises(BagError, match="truncated or corrupt"):
            list_bag(path)

    def test_paths_that_are_no_bag(self, tmp_path):
        self._raises(tmp_path / "absent.bag", "no such file or folder")
        csv = tmp_path / "poses.csv"
        csv.write_text("0,0,0,0,0,0,0,1\n")
        self._raises(csv, r"not a bag: expected a ROS 1 .bag file, a ROS 2 bag folder")
        folder = tmp_path / "folder"
        folder.mkdir()
        (folder / "x.mcap").write_bytes(b"")
        self._raises(folder, r"a folder without metadata.yaml is not a ROS 2 bag; it holds 'x.mcap': pass one")
        garbage = tmp_path / "garbage.bag"
        garbage.write_bytes(b"not a bag at all" * 10)
        self._raises(garbage, r"cannot open the ROS 1 bag: .*truncated or corrupt")

    def test_without_rosbags_the_install_line(self, mcap_bag, monkeypatch):
        monkeypatch.setitem(sys.modules, "rosbags", None)
        monkeypatch.setitem(sys.modules, "rosbags.highlevel", None)
        bags._rosbags.cache_clear()
        try:
            with pytest.raises(InvalidInputError, match=r'pip install "axxb-cv\[ros\]"'):
                read_bag_stream(mcap_bag, topic="/eye/pose")
        finally:
            bags._rosbags.cache_clear()

    def test_is_bag(self, bag, tmp_path):
        assert bags.is_bag(bag[1])
        assert not bags.is_bag(tmp_path / "hand.csv")


# ----------------------------------------------------------------------------------
# axxb-realign on a bag: the same answer as on the CSV files it was written from
# ----------------------------------------------------------------------------------
SAMPLE = Path(__file__).resolve().parent.parent / "sample_data"


def _sample_bag(tmp_path, fmt):
    """The bundled sample streams as PoseStamped topics /hand and /eye of one bag."""
    from axxb_cv.association import read_poses

    msgs = _Msgs(fmt == "ros1")
    out = []
    for topic, name in (("/hand", "hand_stream.csv"), ("/eye", "eye_stream.csv")):
        stream = read_poses(SAMPLE / name)
        for ns, T in zip(_ns(stream.t), stream.T):
            out.append((topic, "geometry_msgs/msg/PoseStamped", int(ns),
                        msgs.make("geometry_msgs/msg/PoseStamped", int(ns), "base", T)))
    return write_bag(tmp_path / f"sample_{fmt}", fmt, out)


@pytest.mark.slow
@pytest.mark.parametrize("fmt", FORMATS)
def test_realign_on_a_bag_equals_the_csv_path(tmp_path, fmt):
    import json

    from axxb_cv.association import _cli as cli

    bag = _sample_bag(tmp_path, fmt)
    assert cli.main([str(SAMPLE / "hand_stream.csv"), str(SAMPLE / "eye_stream.csv"),
                     "--json", str(tmp_path / "csv.json"), "--no-progress"]) == 0
    assert cli.main([str(bag), str(bag), "--hand-topic", "/hand", "--eye-topic", "/eye",
                     "--json", str(tmp_path / "bag.json"), "--no-progress"]) == 0
    a = json.loads((tmp_path / "csv.json").read_text())
    b = json.loads((tmp_path / "bag.json").read_text())
    # The sample's stamps have microsecond resolution, exact in nanoseconds: the same streams.
    assert b["time_offset_s"] == pytest.approx(a["time_offset_s"], abs=1e-9)
    np.testing.assert_allclose(b["X"], a["X"], atol=1e-9)
    assert {k for k in a if k not in ("inputs", "outputs")} == {k for k in b if k not in ("inputs", "outputs")}


def test_list_prints_the_topics_and_exits_0(tmp_path, capsys):
    from axxb_cv.association import _cli as cli

    bag = _sample_bag(tmp_path, "mcap")
    assert cli.main(["--list", str(bag)]) == 0
    out = capsys.readouterr().out
    assert "/hand" in out and "/eye" in out and "PoseStamped" in out


def test_a_missing_topic_exits_2_naming_the_nearest(tmp_path, capsys):
    from axxb_cv.association import _cli as cli

    bag = _sample_bag(tmp_path, "sqlite3")
    assert cli.main([str(bag), str(bag), "--hand-topic", "/hands", "--eye-topic", "/eye",
                     "--json", str(tmp_path / "r.json"), "--no-progress"]) == 2
    assert "/hand" in capsys.readouterr().err
    assert not (tmp_path / "r.json").exists()


def test_the_sample_bag_holds_the_sample_streams():
    # sample_data/streams.bag is written by sample_data/make_bag.py from the first 30 s of the
    # sample CSV streams: the same stamps (microseconds, exact in nanoseconds) and poses.
    from axxb_cv.association import read_poses, realign

    path = SAMPLE / "streams.bag"
    hand = read_bag_stream(path, frames=("base_link", "tool0"))
    eye = read_bag_stream(path, frames=("camera_optical_frame", "target"))
    for stream, name in ((hand, "hand_stream.csv"), (eye, "eye_stream.csv")):
        csv = read_poses(SAMPLE / name)
        k = len(stream.t)
        np.testing.assert_allclose(stream.t, csv.t[:k], rtol=0, atol=1e-6)
        np.testing.assert_allclose(stream.T, csv.T[:k], atol=1e-9)
    # The sample's offset (sample_data/STREAMS.md: 1.234 s) from 30 s of it, within 2 ms.
    assert abs(realign(hand, eye).delta - 1.234) < 2e-3
