"""Pose streams from ROS bags: ROS 1 ``.bag`` files and ROS 2 bags (sqlite3 or mcap).

A robot arm under ROS publishes its poses as tf transforms (``tf2_msgs/TFMessage`` on
``/tf``, fixed ones on ``/tf_static``); a marker or target detector publishes
``geometry_msgs/PoseStamped``.  :func:`read_bag_stream` turns either into a
:class:`~axxb_cv.streams.PoseStream`, and :func:`list_bag` says what a bag holds.

Sources
-------
Pose topics
    ``geometry_msgs/PoseStamped``, ``PoseWithCovarianceStamped`` (the covariance is
    ignored), ``TransformStamped`` and ``nav_msgs/Odometry`` (its pose; the twist is
    ignored).  A ``PoseStamped`` in ``header.frame_id`` maps points of the posed body to
    ``header.frame_id``; a ``TransformStamped`` or an ``Odometry`` maps ``child_frame_id``
    coordinates to ``header.frame_id`` coordinates: ``T_child2parent`` in this project's
    naming.  Every message of a topic must carry the same frames.
tf
    ``frames=(A, B)`` gives ``T_B2A``, the pose of frame ``B`` in frame ``A`` (what tf2's
    ``lookup_transform(A, B, t)`` returns: it maps ``B`` coordinates to ``A``
    coordinates).  The two frames need not be neighbours: the transform is composed along
    the tf tree, up from each frame to their nearest common ancestor ``C``, as
    ``inv(T_A2C) T_B2C``.  A link of the chain on a ``tf_static`` topic is constant (its
    last message); a link on ``/tf`` is interpolated at every sample time, SLERP for the
    rotation and linear for the translation (:meth:`PoseStream.interpolate`), never
    extrapolated and never across a gap of that link.  The output is sampled at the
    stamps of the link that changes fastest (most samples per second; ``stamps_from``
    chooses another) where every link of the chain can be interpolated.  Leading ``/``
    of frame names are ignored, as tf2 does.

Times are ``header.stamp`` (when the pose was measured), in seconds; with
``use_receive_time=True`` the bag's record times (when the recorder received the
message) instead.  Positions are in the bag's unit (metres in ROS), quaternions ROS's
``(x, y, z, w)`` converted to the project's scalar-first order.

Order
-----
Messages in a bag are in the order they were received, not in the order of their
stamps: the stamps go through the rule of :func:`axxb_cv.association._io.order_stamps`,
as those of CSV files do.  Stamps a little out of order are sorted with a
:class:`BagWarning`; a stamp :data:`~axxb_cv.association._io.MAX_DISORDER_PERIODS`
median periods or more before an earlier one is refused; repeated stamps are dropped
(the first message is kept) with a warning.

Errors
------
What a user meets raises :class:`BagError` (an
:class:`~axxb_cv.errors.InvalidInputError`, and a
:class:`~axxb_cv.association._io.PoseFileError` with ``line`` None) whose message names
the bag, the topic or frame and, for a name not found, the nearest ones: a missing
topic or frame, frames in separate tf trees (naming both trees), a message type that is
not a pose, an empty topic, a truncated or corrupt bag.

Messages that say which argument to pass name :func:`read_bag_stream`'s keywords
(``pass one as topic=``, ``use_receive_time=True``): the message is a :class:`BagText`, a
``str`` in that spelling.  ``axxb-realign`` reports the same error with its own flags for
the input concerned (``pass one as --eye-topic``, ``--receive-time``) through
:func:`with_flags`; :data:`BAG_FLAGS` is the one table of those flags, from which the
command's parser takes them too.

Reading bags needs the ``rosbags`` package (pure Python), the ``[ros]`` extra; it is
imported on first use.
"""
from __future__ import annotations

import contextlib
import difflib
import functools
import os
import shlex
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from axxb_cv import geometry as geo
from axxb_cv import _optional_dependencies as _optional
from axxb_cv.errors import InvalidInputError
from axxb_cv._warning_context import warn
from axxb_cv.streams import PoseStream

from . import _rosmsg
from ._io import (QUATERNION_NORM_WARNING, PoseFileError, PoseFileWarning, _same_poses,
                 disorder_message, duplicate_message, order_stamps, too_late_rule)

__all__ = ["BagError", "BagWarning", "BagSummary", "TopicSummary", "FrameSummary", "BagText", "read_bag_stream",
           "list_bag", "is_bag", "with_flags", "bag_flag", "POSE_TYPES", "TF_TYPES", "TF_TOPICS", "BAG_SUFFIXES",
           "BAG_FLAGS"]

#: Message types read as pose streams by ``topic=``.
POSE_TYPES = tuple(_rosmsg.POSE_LAYOUTS)
#: Message types read as tf by ``frames=``.
TF_TYPES = _rosmsg.TF_TYPES
#: Where tf lives by default; a topic whose name ends in ``tf_static`` holds static links.
TF_TOPICS = ("/tf", "/tf_static")
#: File name endings of bags: ROS 1, ROS 2 mcap, ROS 2 sqlite3 (a ROS 2 bag is also a folder).
BAG_SUFFIXES = (".bag", ".mcap", ".db3")

_TYPE_NAMES = ", ".join(t.replace("/msg/", "/") for t in POSE_TYPES)
_DAMAGED = "the bag is truncated or corrupt (a recording that was not closed properly?)"
_NS = 1_000_000_000


class BagError(PoseFileError):
    """A bag, topic or frame that cannot give a pose stream.

    Attributes
    ----------
    path : str
        The bag as given.
    line : None
        (A :class:`PoseFileError` attribute; bags have no lines.)
    rule : str
        What was expected and what came.
    topic : str or None
        The topic concerned, if any.
    frame : str or None
        The tf frame concerned, if any.
    """

    def __init__(self, path, rule, *, topic=None, frame=None):
        self.topic = topic
        self.frame = frame
        super().__init__(path, None, rule)


class BagWarning(PoseFileWarning):
    """Something in a bag was repaired on reading (stamps sorted, repeats dropped, quaternions normalised)."""


# ----------------------------------------------------------------------------------
# messages that name arguments
# ----------------------------------------------------------------------------------
#: The arguments of :func:`read_bag_stream` that ``axxb-realign`` sets, and its flags for
#: them; ``{stream}`` stands for ``hand`` or ``eye``, the input the command reads the stream
#: for.  The command's parser takes its bag flags from here (:func:`bag_flag`), and
#: :func:`with_flags` renders this module's messages with them.
BAG_FLAGS = {"topic": "--{stream}-topic", "frames": "--{stream}-frames", "use_receive_time": "--receive-time"}
_STREAMS = ("hand", "eye")


def bag_flag(keyword: str, stream: str) -> str:
    """The ``axxb-realign`` flag that sets the argument ``keyword`` of :func:`read_bag_stream`.

    Parameters
    ----------
    keyword : str
        A key of :data:`BAG_FLAGS` (``"topic"``, ``"frames"``, ``"use_receive_time"``).
    stream : {"hand", "eye"}
        The input the flag is for (``--receive-time`` is one flag for both).

    Returns
    -------
    str
        ``bag_flag("topic", "eye")`` is ``"--eye-topic"``.
    """
    if stream not in _STREAMS:
        raise ValueError(f"stream={stream!r}; expected 'hand' or 'eye'")
    return BAG_FLAGS[keyword].format(stream=stream)


@dataclass(frozen=True)
class _Arg:
    """An argument of :func:`read_bag_stream` inside a message.

    ``library`` is how a Python caller writes it (``topic='/pose'``, ``frames=(parent,
    child)``); on the command line it is the flag of ``name`` followed by ``cli_value``
    (``--eye-topic /pose``, ``--eye-frames PARENT,CHILD``), or the flag alone.
    """

    name: str
    library: str
    cli_value: str = ""

    def render(self, stream):
        if stream is None:
            return self.library
        flag = bag_flag(self.name, stream)
        return f"{flag} {self.cli_value}" if self.cli_value else flag


@dataclass(frozen=True)
class _Either:
    """Text that differs between the two readers: ``library`` and ``cli`` are tuples of parts."""

    library: tuple
    cli: tuple

    def render(self, stream):
        return _render(self.library if stream is None else self.cli, stream)


def _render(parts, stream):
    return "".join(p if isinstance(p, str) else p.render(stream) for p in parts)


def _flat(parts):
    for p in parts:
        if isinstance(p, BagText):
            yield from p.parts
        elif isinstance(p, (_Arg, _Either)):
            yield p
        else:
            yield str(p)


class BagText(str):
    """A message that names arguments of :func:`read_bag_stream`.

    It is a ``str`` in the library's spelling (``pass one as topic=``), so Python code that
    prints or matches it sees the keywords; :meth:`flags` gives the same message with the
    flags ``axxb-realign`` has for one of its inputs (``pass one as --eye-topic``).
    """

    parts: tuple

    def __new__(cls, *parts):
        flat = tuple(_flat(parts))
        obj = super().__new__(cls, _render(flat, None))
        obj.parts = flat
        return obj

    def flags(self, stream: str) -> str:
        """The message with the flags of the input ``stream`` (``"hand"`` or ``"eye"``)."""
        if stream not in _STREAMS:
            raise ValueError(f"stream={stream!r}; expected 'hand' or 'eye'")
        return _render(self.parts, stream)

    def __reduce__(self):
        return (_bag_text, (self.parts,))


def _bag_text(parts):
    return BagText(*parts)


def _topic_arg(topic=None):
    return _Arg("topic", "topic=" if topic is None else f"topic={topic!r}", "" if topic is None else str(topic))


def _frames_arg(frames=None):
    if frames is None:
        return _Arg("frames", "frames=(parent, child)", "PARENT,CHILD")
    names = frames if isinstance(frames, (tuple, list)) and all(isinstance(f, str) for f in frames) else None
    return _Arg("frames", f"frames={frames!r}", ",".join(names) if names is not None else str(frames))


_RECEIVE_TIME = _Arg("use_receive_time", "use_receive_time=True")
# The command has no flag for tf_topics: it reads the default ones.
_TF_TOPICS_ARG = _Either(("pass tf_topics=",),
                         (f"axxb-realign reads {' and '.join(TF_TOPICS)} only (read_bag_stream's tf_topics= "
                          "reads others)",))


def _listed(path):
    """Where to find the names to pass: :func:`list_bag`, or ``axxb-realign --list``."""
    what = "lists the bag's topics and tf frames"
    return _Either((f" (list_bag({os.fspath(path)!r}) {what})",),
                   (f" (axxb-realign --list {shlex.quote(os.fspath(path))} {what})",))


def with_flags(error: Exception, stream: str) -> Exception:
    """``error`` as ``axxb-realign`` reports it for its input ``stream``: flags, not keywords.

    Parameters
    ----------
    error : Exception
        Raised by :func:`read_bag_stream` (a :class:`BagError`, or an
        :class:`~axxb_cv.errors.InvalidInputError` for malformed arguments).
    stream : {"hand", "eye"}
        The input the stream was read for.

    Returns
    -------
    Exception
        An exception of the same kind whose message names the flags (``--eye-topic``,
        ``--hand-frames PARENT,CHILD``, ``--receive-time``) where ``error``'s names the
        keywords (``topic=``, ``frames=(parent, child)``, ``use_receive_time=True``); an
        error whose message names none is returned as it is.
    """
    if isinstance(error, BagError):
        if not isinstance(error.rule, BagText):
            return error
        return BagError(error.path, error.rule.flags(stream), topic=error.topic, frame=error.frame)
    if len(error.args) == 1 and isinstance(error.args[0], BagText):
        return InvalidInputError(error.args[0].flags(stream))
    return error


def _nearest(word, names, n=3):
    return difflib.get_close_matches(word, list(names), n=n, cutoff=0.5)


def _listing(names, limit=12):
    names = list(names)
    shown = ", ".join(repr(x) for x in names[:limit])
    return shown + (f" and {len(names) - limit} more" if len(names) > limit else "")


# ----------------------------------------------------------------------------------
# opening
# ----------------------------------------------------------------------------------
@functools.cache
def _rosbags():
    """``(AnyReader, default typestore)``, importing rosbags on first use."""
    if "ros" in _optional.EXTRAS:
        _optional.require_extra("ros", "reading ROS bags")
    try:
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore
    except ImportError as exc:
        raise InvalidInputError("reading ROS bags needs the optional dependency rosbags, which is not installed: "
                                f"{_optional.install_line('ros')}") from exc
    # For ROS 2 bags recorded without message definitions (older distributions): the
    # pose and tf types read here have not changed between distributions.
    return AnyReader, get_typestore(Stores.ROS2_HUMBLE)


def is_bag(path) -> bool:
    """Whether ``path`` names a bag (by its ending, or a folder with ``metadata.yaml``) rather than a pose file."""
    p = Path(os.fspath(path))
    return p.suffix.lower() in BAG_SUFFIXES or (p.is_dir() and (p / "metadata.yaml").is_file())


def _kind(path, p: Path) -> str:
    """``"ROS 1"``, ``"ROS 2 (mcap)"`` or ``"ROS 2 (sqlite3)"``; BagError for what is no bag."""
    if not p.exists():
        raise BagError(path, "no such file or folder")
    if p.is_dir():
        if not (p / "metadata.yaml").is_file():
            inside = sorted(x.name for x in p.iterdir() if x.suffix in BAG_SUFFIXES)
            raise BagError(path, "a folder without metadata.yaml is not a ROS 2 bag"
                                 + (f"; it holds {_listing(inside)}: pass one of them" if inside else ""))
        suffixes = {x.suffix for x in p.iterdir()}
        return "ROS 2 (mcap)" if ".mcap" in suffixes else "ROS 2 (sqlite3)" if ".db3" in suffixes else "ROS 2"
    kinds = {".bag": "ROS 1", ".mcap": "ROS 2 (mcap)", ".db3": "ROS 2 (sqlite3)"}
    if p.suffix not in kinds:
        raise BagError(path, f"not a bag: expected a ROS 1 .bag file, a ROS 2 bag folder (with metadata.yaml) or "
                             f"its .mcap or .db3 file, got a {p.suffix or 'file without ending'}")
    return kinds[p.suffix]


class _Bag:
    """An open bag: its topics, and its messages with rosbags' errors turned into :class:`BagError`."""

    def __init__(self, path, reader, kind):
        self.path, self.reader, self.kind = path, reader, kind
        self.ros2 = bool(reader.is2)
        self.topics = reader.topics  # name -> TopicInfo(msgtype, msgdef, msgcount, connections)

    def messages(self, topics):
        """``(topic, receive time ns, raw bytes)`` of the messages of ``topics``, in receive order."""
        conns = [c for c in self.reader.connections if c.topic in set(topics)]
        if not conns:
            return  # (rosbags reads every topic when given no connection)
        it = self.reader.messages(connections=conns)
        while True:
            try:
                conn, t, raw = next(it)
            except StopIteration:
                return
            except Exception as exc:  # whatever the storage library meets in a damaged file
                raise BagError(self.path, f"cannot read the messages of {_listing(topics)}: {exc}; {_DAMAGED}",
                               topic=topics[0] if len(topics) == 1 else None) from exc
            yield conn.topic, t, raw

    def deserialize(self, raw, msgtype, topic):
        try:
            return self.reader.deserialize(raw, msgtype)
        except Exception as exc:  # a message that does not parse as its type
            raise BagError(self.path, f"topic {topic!r}: a message does not parse as {msgtype} ({exc}); {_DAMAGED}",
                           topic=topic) from exc


@contextlib.contextmanager
def _opened(path):
    AnyReader, typestore = _rosbags()
    p = Path(os.fspath(path))
    kind = _kind(path, p)
    try:
        reader = AnyReader([p], default_typestore=typestore)
        reader.open()
    except Exception as exc:  # rosbags' and its storage libraries' errors on a damaged or foreign file
        raise BagError(path, f"cannot open the {kind} bag: {exc}; {_DAMAGED}") from exc
    try:
        yield _Bag(path, reader, kind)
    finally:
        with contextlib.suppress(Exception):
            reader.close()


# ----------------------------------------------------------------------------------
# from numbers to a stream
# ----------------------------------------------------------------------------------
def _seconds(sec, nanosec) -> np.ndarray:
    """Float seconds from integer seconds and nanoseconds (the closest float64 to their sum)."""
    return np.asarray(sec, dtype=np.int64).astype(np.float64) + np.asarray(nanosec, dtype=np.int64) * 1e-9


def _receive_seconds(ns) -> np.ndarray:
    ns = np.asarray(ns, dtype=np.int64)
    return _seconds(ns // _NS, ns % _NS)


def _poses(path, where, values, t, keys):
    """Positions ``(n, 3)`` and unit scalar-first quaternions ``(n, 4)`` from ``(x, y, z, qx, qy, qz, qw)`` rows.

    Raises BagError for non-finite numbers and zero quaternions, naming message and stamp.
    """
    bad = np.flatnonzero(~np.isfinite(values).all(axis=1))
    if bad.size:
        k = int(bad[0])
        raise BagError(path, f"{where}: message {k} (from 0, in record order; stamp {t[k]!r}) holds "
                             f"{values[k].tolist()}; values must be finite", **keys)
    q_xyzw = values[:, 3:7]
    norm = np.linalg.norm(q_xyzw, axis=1)
    bad = np.flatnonzero(norm < 1e-6)
    if bad.size:
        k = int(bad[0])
        raise BagError(path, f"{where}: message {k} (from 0, in record order; stamp {t[k]!r}) has the quaternion "
                             "(x, y, z, w) = "
                             f"{tuple(q_xyzw[k].tolist())}; it is not a rotation (an orientation left unset?)", **keys)
    far = np.flatnonzero(np.abs(norm - 1.0) > QUATERNION_NORM_WARNING)
    if far.size:
        warn(f"{path}: {where}: {far.size} quaternion(s) far from unit norm (| |q| - 1 | up to "
                      f"{np.max(np.abs(norm[far] - 1.0)):.3g}), normalised", BagWarning, stacklevel=4)
    q = np.concatenate([q_xyzw[:, 3:], q_xyzw[:, :3]], axis=1) / norm[:, None]
    return values[:, :3].copy(), q


def _in_order(path, where, t, positions, q, keys, use_receive_time):
    """``(t, positions, q)`` sorted by stamp without repeats (the rule of :func:`order_stamps`)."""
    so = order_stamps(t)
    if so.in_order:
        return t, positions, q
    if so.too_late is not None:
        k, lead = so.too_late, so.lead
        raise BagError(path, f"{where}: message {k} (from 0, in record order): "
                       + too_late_rule(float(t[k]), float(t[lead]), f"message {lead}", float(t[lead] - t[k]), so.period),
                       **keys)
    if len(so.keep) < 2:
        unset = () if use_receive_time else (
            " (a publisher that leaves header.stamp unset? pass ", _RECEIVE_TIME,
            " to use the times the recorder received the messages)")
        raise BagError(path, BagText(f"{where}: all {len(t)} messages have the stamp {float(t[0])!r}; a stream needs "
                                     "at least 2 distinct times", *unset), **keys)
    if so.late.size:
        warn(f"{path}: {where}: {disorder_message(so)}", BagWarning, stacklevel=4)
    if so.duplicates.size:
        d, k = so.duplicates, so.duplicate_of
        n_diff = int(np.count_nonzero(~_same_poses(positions[d], q[d], positions[k], q[k])))
        warn(f"{path}: {where}: {duplicate_message(d.size, n_diff)}", BagWarning, stacklevel=4)
    keep = so.keep
    return t[keep], positions[keep], q[keep]


# ----------------------------------------------------------------------------------
# pose topics
# ----------------------------------------------------------------------------------
def _pose_topic(bag, topic):
    """The pose topic to read: ``topic`` checked, or the bag's only pose topic."""
    topics = bag.topics
    poses = [n for n, info in topics.items() if info.msgtype in POSE_TYPES and info.msgcount]
    tfs = [n for n, info in topics.items() if info.msgtype in TF_TYPES]
    if topic is None:
        if len(poses) == 1:
            return poses[0]
        if poses:
            what = (f"the bag has {len(poses)} pose topics ({_listing(poses)}): pass one as ", _topic_arg())
            tf = (" or ", _frames_arg(), " to read tf") if tfs else ()
        else:
            what = (f"the bag has no pose topic ({_TYPE_NAMES})",)
            tf = ("; pass ", _frames_arg(), " to read tf") if tfs else ()
        raise BagError(bag.path, BagText("which stream? ", *what, *tf, _listed(bag.path)))
    if topic not in topics:
        # "camera/pose" for "/camera/pose", and back: one slash is no reason to refuse.
        other = "/" + topic if not topic.startswith("/") else topic.lstrip("/")
        if other in topics:
            topic = other
        else:
            near = _nearest(topic, topics)
            raise BagError(bag.path, f"no topic {topic!r} in the bag"
                                     + (f"; nearest: {_listing(near)}" if near else "")
                                     + f"; its topics are {_listing(sorted(topics))}", topic=topic)
    info = topics[topic]
    if info.msgtype in TF_TYPES:
        raise BagError(bag.path, BagText(f"topic {topic!r} holds tf ({info.msgtype}); pass ", _frames_arg(),
                                         " to read the transform between two of its frames", _listed(bag.path)),
                       topic=topic)
    if info.msgtype is None:
        types = sorted({c.msgtype for c in info.connections})
        raise BagError(bag.path, f"topic {topic!r} carries messages of several types ({', '.join(types)}); "
                                 "a stream needs one", topic=topic)
    if info.msgtype not in POSE_TYPES:
        near = [n for n in poses if n != topic]
        raise BagError(bag.path, BagText(f"topic {topic!r} has the type {info.msgtype}, which holds no pose; readable "
                                         f"types are {_TYPE_NAMES}, and tf with ", _frames_arg(),
                                         f"; the bag's pose topics are {_listing(near)}" if near else ""),
                       topic=topic)
    if info.msgcount == 0:
        raise BagError(bag.path, f"topic {topic!r} ({info.msgtype}) has no messages", topic=topic)
    return topic


def _deserialised_pose_topic(bag, topic, msgtype, raws):
    """What :func:`_rosmsg.decode_pose_topic` gives, through rosbags' deserialisation (any layout)."""
    n = len(raws)
    sec = np.empty(n, dtype=np.int64)
    nsec = np.empty(n, dtype=np.int64)
    values = np.empty((n, 7))
    frames = []
    has_child = _rosmsg.POSE_LAYOUTS[msgtype]
    for k, raw in enumerate(raws):
        m = bag.deserialize(raw, msgtype, topic)
        if msgtype.endswith("TransformStamped"):
            p, q = m.transform.translation, m.transform.rotation
        elif msgtype.endswith("PoseStamped"):
            p, q = m.pose.position, m.pose.orientation
        else:  # PoseWithCovarianceStamped, Odometry: a PoseWithCovariance
            p, q = m.pose.pose.position, m.pose.pose.orientation
        sec[k], nsec[k] = m.header.stamp.sec, m.header.stamp.nanosec
        values[k] = (p.x, p.y, p.z, q.x, q.y, q.z, q.w)
        frames.append((m.header.frame_id, m.child_frame_id if has_child else None))
    pairs = {}
    for f in frames:
        pairs[f] = pairs.get(f, 0) + 1
    if len(pairs) > 1:
        parts = [f"{f!r}" + (f" -> {c!r}" if c is not None else "") + f" ({k} messages)" for (f, c), k in pairs.items()]
        raise BagError(bag.path, f"topic {topic!r} mixes poses in different frames: {', '.join(parts[:6])}; a stream "
                                 "is one transform over time", topic=topic, frame=frames[0][0])
    frame, child = frames[0]
    return {"sec": sec, "nanosec": nsec, "frame_id": frame, "child_frame_id": child, "values": values}


def _read_pose_topic(bag, topic, use_receive_time, max_gap, name, decode=True):
    msgtype = bag.topics[topic].msgtype
    recv, raws = [], []
    for _, t, raw in bag.messages([topic]):
        recv.append(t)
        raws.append(raw)
    if not raws:
        raise BagError(bag.path, f"topic {topic!r} ({msgtype}) has no messages", topic=topic)
    dec = _rosmsg.decode_pose_topic(raws, msgtype, bag.ros2) if decode else None
    if dec is None:
        dec = _deserialised_pose_topic(bag, topic, msgtype, raws)
    t = _receive_seconds(recv) if use_receive_time else _seconds(dec["sec"], dec["nanosec"])
    keys = {"topic": topic}
    where = f"topic {topic!r}"
    positions, q = _poses(bag.path, where, dec["values"], t, keys)
    t, positions, q = _in_order(bag.path, where, t, positions, q, keys, use_receive_time)
    return PoseStream.from_arrays(t, positions, q, max_gap=max_gap,
                                  name=name if name is not None else f"{os.path.basename(os.fspath(bag.path))} {topic}")


# ----------------------------------------------------------------------------------
# tf
# ----------------------------------------------------------------------------------
@dataclass(eq=False)
class _Link:
    """The messages of one tf link ``parent -> child`` on one kind of topic (static or not)."""

    parent: str
    child: str
    static: bool
    topic: str
    sec: list
    nsec: list
    recv: list
    values: list

    @property
    def name(self) -> str:
        return f"tf link {self.parent!r} -> {self.child!r} on {self.topic!r}"


class _Tree:
    """Every tf link of a bag, by child frame (a frame has one parent in a tree)."""

    def __init__(self, path, links):
        self.path = path
        self.by_child = {}  # child -> {parent: {"static": _Link, "dynamic": _Link}}
        for link in links.values():
            kinds = self.by_child.setdefault(link.child, {}).setdefault(link.parent, {})
            kinds["static" if link.static else "dynamic"] = link
        self.frames = set(self.by_child)
        for parents in self.by_child.values():
            self.frames |= set(parents)

    def parent(self, frame):
        """The parent of ``frame`` (None for a root); BagError when the data gives it two."""
        parents = self.by_child.get(frame)
        if not parents:
            return None
        if len(parents) > 1:
            parts = []
            for p, kinds in parents.items():
                n = sum(len(link.sec) for link in kinds.values())
                parts.append(f"{p!r} ({n} messages on {', '.join(sorted({k.topic for k in kinds.values()}))})")
            raise BagError(self.path, f"frame {frame!r} has {len(parents)} parents in the tf data: {', '.join(parts)}; "
                                      "tf needs a tree, in which each frame has one parent", frame=frame)
        return next(iter(parents))

    def up(self, frame):
        """``[frame, its parent, ..., the root]``."""
        out = [frame]
        while (p := self.parent(out[-1])) is not None:
            if p in out:
                raise BagError(self.path, f"the tf links form a loop: {' -> '.join(out + [p])}", frame=frame)
            out.append(p)
        return out

    def root(self, frame):
        return self.up(frame)[-1]

    def members(self, root):
        """The frames of the tree whose root is ``root``, sorted."""
        return sorted(f for f in self.frames if self._root_quiet(f) == root)

    def _root_quiet(self, frame):
        with contextlib.suppress(BagError):
            return self.root(frame)
        return None

    def link(self, child):
        """The link from ``child`` to its parent: the dynamic one when both kinds exist."""
        kinds = self.by_child[child][self.parent(child)]
        return kinds.get("dynamic") or kinds["static"]


def _tf_topics(bag, tf_topics):
    topics = bag.topics
    present = [t for t in tf_topics if t in topics]
    tf_like = sorted(n for n, info in topics.items() if info.msgtype in TF_TYPES)
    if not present:
        other = [t for t in tf_like if t not in tf_topics]
        raise BagError(bag.path, BagText(f"no tf topic {_listing(tf_topics)} in the bag",
                                         *((f"; its tf topics are {_listing(other)}: ", _TF_TOPICS_ARG) if other else
                                           (f"; its topics are {_listing(sorted(topics))}",))),
                       topic=tf_topics[0])
    for t in present:
        if topics[t].msgtype not in TF_TYPES:
            raise BagError(bag.path, f"topic {t!r} has the type {topics[t].msgtype}; tf topics hold "
                                     f"{' or '.join(TF_TYPES)}", topic=t)
    if not any(topics[t].msgcount for t in present):
        raise BagError(bag.path, f"the tf topics {_listing(present)} have no messages", topic=present[0])
    return present


def _read_tree(bag, tf_topics, decode=True):
    links = {}
    for topic, recv, raw in bag.messages(tf_topics):
        static = topic.rstrip("/").endswith("tf_static")
        records = None
        if decode:
            with contextlib.suppress(_rosmsg.LayoutError):
                records = _rosmsg.decode_tf_message(raw, bag.ros2)
        if records is None:
            m = bag.deserialize(raw, bag.topics[topic].msgtype, topic)
            records = [(tr.header.stamp.sec, tr.header.stamp.nanosec, tr.header.frame_id, tr.child_frame_id,
                        (tr.transform.translation.x, tr.transform.translation.y, tr.transform.translation.z,
                         tr.transform.rotation.x, tr.transform.rotation.y, tr.transform.rotation.z,
                         tr.transform.rotation.w)) for tr in m.transforms]
        for sec, nsec, parent, child, values in records:
            parent, child = parent.lstrip("/"), child.lstrip("/")
            key = (parent, child, static)
            link = links.get(key)
            if link is None:
                link = links[key] = _Link(parent, child, static, topic, [], [], [], [])
            link.sec.append(sec)
            link.nsec.append(nsec)
            link.recv.append(recv)
            link.values.append(values)
    return _Tree(bag.path, links)


def _frame_error(tree, frame, role):
    near = _nearest(frame, tree.frames)
    return BagError(tree.path, BagText(f"no frame {frame!r} (", role, ") in the tf tree",
                                       f"; nearest: {_listing(near)}" if near else "",
                                       f"; its frames are {_listing(sorted(tree.frames))}"), frame=frame)


def _tree_text(tree, root):
    members = tree.members(root)
    return f"the tree of {root!r} ({len(members)} frames: {_listing(members, 8)})"


def _link_stream(path, link, use_receive_time):
    """A dynamic link as a PoseStream (``t`` seconds, ``T_child2parent``), in stamp order."""
    values = np.asarray(link.values, dtype=np.float64).reshape(-1, 7)
    t = _receive_seconds(link.recv) if use_receive_time else _seconds(link.sec, link.nsec)
    keys = {"topic": link.topic, "frame": link.child}
    positions, q = _poses(path, link.name, values, t, keys)
    t, positions, q = _in_order(path, link.name, t, positions, q, keys, use_receive_time)
    return PoseStream.from_arrays(t, positions, q, name=link.name)


def _static_transform(path, link):
    """The last message of a static link, ``(4, 4)`` ``T_child2parent``."""
    values = np.asarray(link.values[-1:], dtype=np.float64)
    positions, q = _poses(path, link.name, values, _seconds(link.sec[-1:], link.nsec[-1:]),
                          {"topic": link.topic, "frame": link.child})
    if len(link.values) > 1:
        allv = np.asarray(link.values, dtype=np.float64)
        if np.ptp(allv, axis=0).max() > 1e-9:
            warn(f"{path}: {link.name}: {len(link.values)} messages with different transforms; the last is "
                          "used", BagWarning, stacklevel=4)
    return geo.make_transform(geo.matrix_from_quat(q), positions)[0]


def _read_tf_stream(bag, frames, stamps_from, use_receive_time, tf_topics, max_gap, name, decode=True):
    try:
        a, b = frames if not isinstance(frames, str) else ()  # a string is no pair, even of 2 characters
    except (TypeError, ValueError):
        raise InvalidInputError(_not_two_frames(frames)) from None
    if not (isinstance(a, str) and isinstance(b, str) and a.strip("/") and b.strip("/")):
        raise InvalidInputError(_not_two_frames(frames))
    a, b = a.lstrip("/"), b.lstrip("/")
    if a == b:
        raise InvalidInputError(BagText(_frames_arg(frames), " names one frame twice; the transform of a frame to "
                                        "itself is the identity"))
    present = _tf_topics(bag, tuple(tf_topics))
    tree = _read_tree(bag, present, decode=decode)
    flag = _Arg("frames", "frames")
    for frame, role in ((a, _Either(("the parent, frames[0]",), ("the parent, the first name of ", flag))),
                        (b, _Either(("the child, frames[1]",), ("the child, the second name of ", flag)))):
        if frame not in tree.frames:
            raise _frame_error(tree, frame, role)
    up_a, up_b = tree.up(a), tree.up(b)
    common = next((f for f in up_b if f in set(up_a)), None)
    if common is None:
        raise BagError(bag.path, f"frames {a!r} and {b!r} are not connected in the tf data: {a!r} is in "
                                 f"{_tree_text(tree, up_a[-1])}, {b!r} in {_tree_text(tree, up_b[-1])}", frame=b)
    # The links used: from each frame up to (not including) the common ancestor.
    chain_a, chain_b = up_a[:up_a.index(common)], up_b[:up_b.index(common)]
    links = {child: tree.link(child) for child in chain_a + chain_b}
    dynamic = {child: link for child, link in links.items() if not link.static}
    chain_text = _chain_text(chain_a, chain_b, common)
    if not dynamic:
        raise BagError(bag.path, f"every link between {a!r} and {b!r} ({chain_text}) is static: they give one "
                                 "constant transform, not a stream", frame=b)
    for child, link in dynamic.items():
        if len(link.sec) < 2:
            raise BagError(bag.path, f"{link.name} has 1 message; a moving link needs at least 2 to be interpolated "
                                     "(if it does not move, it belongs on /tf_static)", topic=link.topic, frame=child)
    streams = {child: _link_stream(bag.path, link, use_receive_time) for child, link in dynamic.items()}
    if stamps_from is None:
        clock = max(streams, key=lambda c: (len(streams[c]) / max(streams[c].duration, 1e-300), len(streams[c])))
    else:
        clock = str(stamps_from).lstrip("/")
        if clock not in streams:
            choices = ", ".join(f"{c!r} ({dynamic[c].parent!r} -> {c!r}, {streams[c].rate:.4g} Hz)" for c in streams)
            raise InvalidInputError(f"stamps_from={stamps_from!r} is not the child frame of a moving link between "
                                    f"{a!r} and {b!r} ({chain_text}); those are {choices}")
    t = streams[clock].t
    valid = np.ones(len(t), dtype=bool)
    at = {}
    for child, s in streams.items():
        if child == clock:
            at[child] = s.T  # its own samples, exactly
        else:
            at[child], ok = s.interpolate(t)
            valid &= ok
    if np.count_nonzero(valid) < 2:
        spans = "; ".join(f"{dynamic[c].name}: [{s.start!r}, {s.end!r}] s" for c, s in streams.items())
        raise BagError(bag.path, f"the moving links between {a!r} and {b!r} can be interpolated together at "
                                 f"{np.count_nonzero(valid)} of the {len(t)} stamps of {dynamic[clock].name} "
                                 f"(their spans: {spans}); a stream needs at least 2", frame=b)
    t = t[valid]

    def up_to_common(chain):
        """``T_frame2common`` at the valid samples, ``(m, 4, 4)``: each link's ``T_child2parent`` applied in turn."""
        M = np.broadcast_to(np.eye(4), (len(t), 4, 4))
        for child in chain:
            L = at[child][valid] if child in at else _static_transform(bag.path, links[child])
            M = L @ M
        return M

    T = geo.se3_inverse(up_to_common(chain_a)) @ up_to_common(chain_b)
    if name is None:
        name = f"{os.path.basename(os.fspath(bag.path))} tf {a} -> {b}"
    # Products of exact rotations are rotations to rounding: validated (and projected) as any input.
    return PoseStream(t, T, max_gap=max_gap, name=name)


def _not_two_frames(frames):
    return BagText(_frames_arg(frames), "; expected ", _Either(("(parent, child)",), ("PARENT,CHILD",)),
                   ": two tf frame names")


def _chain_text(chain_a, chain_b, common):
    """``'camera' -> 'tool0' -> 'tcp'``: the frames from ``A`` up to ``common`` and down to ``B``."""
    return " -> ".join(repr(f) for f in chain_a + [common] + list(reversed(chain_b)))


# ----------------------------------------------------------------------------------
# public
# ----------------------------------------------------------------------------------
def read_bag_stream(path, *, topic: str | None = None, frames=None, stamps_from: str | None = None,
                    use_receive_time: bool = False, tf_topics=TF_TOPICS, max_gap: float | None = None,
                    name: str | None = None) -> PoseStream:
    """Read one pose stream from a ROS 1 or ROS 2 bag.

    Parameters
    ----------
    path : str or os.PathLike
        A ROS 1 ``.bag`` file, a ROS 2 bag folder (with ``metadata.yaml``), or a ROS 2
        ``.mcap`` or ``.db3`` file on its own.
    topic : str, optional
        A topic of one of :data:`POSE_TYPES`.  Default: the bag's only pose topic, when
        ``frames`` is not given.
    frames : (str, str), optional
        ``(A, B)``: read ``T_B2A`` (the pose of tf frame ``B`` in frame ``A``; ``A`` is
        the parent side, as ``header.frame_id``, ``B`` the child side, as
        ``child_frame_id``) from the tf topics, composed along the tf tree.
    stamps_from : str, optional
        With ``frames``: the child frame of the moving link whose stamps the stream is
        sampled at.  Default: the link with the most samples per second.
    use_receive_time : bool
        Stamp with the bag's record times instead of ``header.stamp``.
    tf_topics : sequence of str
        Where to read tf (those present are read; names ending in ``tf_static`` hold
        static links).
    max_gap : float, optional
        Passed to :class:`PoseStream` (seconds; default 5 median periods).
    name : str, optional
        The stream's name in later messages; default the bag's file name and the topic or
        frames.

    Returns
    -------
    PoseStream
        ``t (n,)`` seconds (the stamps' own clock: epoch seconds for a live system, from 0
        for a simulation), strictly increasing; ``T (n, 4, 4)`` the poses in the bag's
        length unit: for a topic, what its messages hold (``T_child2parent`` for
        ``TransformStamped`` and ``Odometry``, the posed body in ``header.frame_id`` for
        ``PoseStamped``); for ``frames=(A, B)``, ``T_B2A``.

    Raises
    ------
    BagError
        A path that is no bag; a truncated or corrupt bag; a topic not in the bag (with the
        nearest names), of a type that holds no pose, without messages, or whose messages
        change frames; no tf topic; a frame not in the tf data (with the nearest names);
        two frames in separate tf trees (naming both); a frame with two parents; links
        that are all static, or that never overlap in time; stamps 3 sample periods or
        more out of order, fewer than 2 distinct stamps; non-finite values, a zero
        quaternion.
    InvalidInputError
        Without rosbags installed (naming the install line); for malformed arguments:
        both or, on a bag with several pose topics, neither of ``topic`` and
        ``frames``; ``frames`` not two distinct names; ``stamps_from`` not a moving link
        of the chain.

    Warns
    -----
    BagWarning
        Stamps out of order sorted, repeated stamps dropped, quaternions far from unit
        norm normalised, a static link published with different values.
    """
    if topic is not None and frames is not None:
        raise InvalidInputError(BagText(_topic_arg(topic), " and ", _frames_arg(frames),
                                        ": pass one (a pose topic, or two tf frames)"))
    if stamps_from is not None and frames is None:
        raise InvalidInputError("stamps_from chooses a tf link; it needs frames=(parent, child)")
    if isinstance(tf_topics, str):
        tf_topics = (tf_topics,)
    with _opened(path) as bag:
        if frames is not None:
            return _read_tf_stream(bag, frames, stamps_from, use_receive_time, tf_topics, max_gap, name)
        return _read_pose_topic(bag, _pose_topic(bag, topic), use_receive_time, max_gap, name)


@dataclass(frozen=True)
class TopicSummary:
    """One topic of a bag.

    Attributes
    ----------
    name, msgtype : str
    count : int
        Messages.
    rate_hz : float or None
        Messages per second from their record times (pose and tf topics), or the count over
        the bag's duration (other topics, whose messages are not read); None below 2.
    exact_rate : bool
        Whether ``rate_hz`` comes from the record times.
    reads_as : str
        ``"pose"`` (``topic=``), ``"tf"`` (``frames=``) or ``""``.
    """

    name: str
    msgtype: str
    count: int
    rate_hz: float | None
    exact_rate: bool
    reads_as: str


@dataclass(frozen=True)
class FrameSummary:
    """One tf link: ``frame`` and its parent.

    Attributes
    ----------
    frame, parent : str
        ``child_frame_id`` and ``header.frame_id``; the link gives ``T_frame2parent``.
    topic : str
    static : bool
    count : int
        Transforms of this link.
    rate_hz : float or None
        From their header stamps (None when static or fewer than 2 distinct).
    depth : int
        Links between ``frame`` and the root of its tree (for the printed tree).
    """

    frame: str
    parent: str
    topic: str
    static: bool
    count: int
    rate_hz: float | None
    depth: int


@dataclass(frozen=True)
class BagSummary:
    """What a bag holds (:func:`list_bag`); ``str()`` prints it as tables.

    Attributes
    ----------
    path : str
    kind : str
        ``"ROS 1"``, ``"ROS 2 (sqlite3)"`` or ``"ROS 2 (mcap)"``.
    start, end : float or None
        Record times of the first and last message, seconds (None for an empty bag).
    message_count : int
    topics : tuple of TopicSummary
        Sorted by name.
    frames : tuple of FrameSummary
        The tf links, depth first from each root.
    roots : tuple of str
        The roots of the tf trees.
    """

    path: str
    kind: str
    start: float | None
    end: float | None
    message_count: int
    topics: tuple
    frames: tuple
    roots: tuple

    @property
    def duration(self) -> float:
        """Seconds from the first to the last message (0 for an empty bag)."""
        return 0.0 if self.start is None else self.end - self.start

    @property
    def pose_topics(self) -> tuple:
        """The names of the topics readable with ``topic=`` (those with messages)."""
        return tuple(t.name for t in self.topics if t.reads_as == "pose" and t.count)

    def __str__(self) -> str:
        return self.text()

    def text(self, flags: bool = False) -> str:
        """The tables of ``str()``; with ``flags`` the "read as" column names ``axxb-realign``'s flags.

        Parameters
        ----------
        flags : bool, default False
            False: how :func:`read_bag_stream` reads a topic (``topic='/pose'``,
            ``frames=(parent, child)``); True: the flags of the command
            (``--hand-topic|--eye-topic /pose``), and a closing line on how to pass them.

        Returns
        -------
        str
        """
        out = [f"{self.path}: {self.kind} bag, {self.message_count:,} messages over {self.duration:.2f} s"
               + (f" (record times {self.start:.3f} to {self.end:.3f} s)" if self.start is not None else "")]
        if self.topics:
            rows = [("topic", "type", "messages", "rate", "read as")]
            for t in self.topics:
                rate = "-" if t.rate_hz is None else f"{'' if t.exact_rate else '~'}{t.rate_hz:.4g} Hz"
                how = {"pose": _read_as("topic", t.name, f"topic={t.name!r}", flags),
                       "tf": _read_as("frames", "PARENT,CHILD", "frames=(parent, child)", flags)}.get(t.reads_as, "")
                how = how if t.count else ""
                rows.append((t.name, t.msgtype, f"{t.count:,}", rate, how))
            out += [""] + _table(rows, right=(2, 3))
        if self.frames:
            rows = [("tf frame", "parent", "topic", "transforms", "rate")]
            for root in self.roots:
                rows.append((root, "(root)", "", "", ""))
                for f in self.frames:
                    if _root_of(f, self.frames) != root:
                        continue
                    rate = "static" if f.static else ("-" if f.rate_hz is None else f"{f.rate_hz:.4g} Hz")
                    rows.append(("  " * f.depth + f.frame, f.parent, f.topic, f"{f.count:,}", rate))
            out += [""] + _table(rows, right=(3, 4))
        if flags and (self.pose_topics or self.frames):
            ways = [(keyword, value) for keyword, value, present in (("topic", "TOPIC", self.pose_topics),
                                                                     ("frames", "PARENT,CHILD", self.frames))
                    if present]
            each = [" | ".join(f"{bag_flag(keyword, stream)} {value}" for keyword, value in ways)
                    for stream in _STREAMS]
            streams = " ".join(f"({e})" if len(ways) > 1 else e for e in each)
            out += ["", f"both streams from this bag: axxb-realign {shlex.quote(self.path)} {streams}"]
        return "\n".join(out)


def _read_as(keyword, value, library, flags):
    """The "read as" cell: ``library``, or the hand and eye flags of ``keyword`` and ``value``."""
    if not flags:
        return library
    return f"{bag_flag(keyword, 'hand')}|{bag_flag(keyword, 'eye')} {value}"


def _root_of(frame_summary, frames):
    parents = {f.frame: f.parent for f in frames}
    node, seen = frame_summary.frame, set()
    while node in parents and node not in seen:
        seen.add(node)
        node = parents[node]
    return node


def _table(rows, right=()):
    widths = [max(len(r[k]) for r in rows) for k in range(len(rows[0]))]
    lines = []
    for r in rows:
        cells = [c.rjust(w) if k in right else c.ljust(w) for k, (c, w) in enumerate(zip(r, widths))]
        lines.append(("  " + "  ".join(cells)).rstrip())
    return lines


def _rate(t):
    t = np.unique(np.asarray(t, dtype=np.float64))
    return None if len(t) < 2 or t[-1] <= t[0] else (len(t) - 1) / (t[-1] - t[0])


def list_bag(path) -> BagSummary:
    """What a bag holds: its topics (type, count, rate) and its tf frames with their parents.

    Parameters
    ----------
    path : str or os.PathLike
        As for :func:`read_bag_stream`.

    Returns
    -------
    BagSummary
        ``print(list_bag(path))`` shows a table of the topics (which of them
        :func:`read_bag_stream` reads, and how) and the tf trees.

    Raises
    ------
    BagError
        A path that is no bag, a truncated or corrupt bag, a tf topic whose messages do
        not parse.

    Notes
    -----
    Only the messages of pose and tf topics are read (for their rates and the tf frames);
    the rate of another topic is its count over the bag's duration.
    """
    with _opened(path) as bag:
        r = bag.reader
        count = int(r.message_count)
        start = end = None
        if count:
            start = r.start_time / 1e9
            # rosbags' end time is one nanosecond past the last message.
            end = (r.end_time - 1) / 1e9
        readable = [n for n, info in bag.topics.items() if info.msgtype in POSE_TYPES + TF_TYPES]
        recv = {n: [] for n in readable}
        for topic, t, _ in bag.messages(readable):
            recv[topic].append(t)
        topics = []
        for n in sorted(bag.topics):
            info = bag.topics[n]
            msgtype = info.msgtype or ", ".join(sorted({c.msgtype for c in info.connections}))
            reads_as = "pose" if info.msgtype in POSE_TYPES else "tf" if info.msgtype in TF_TYPES else ""
            if n in recv:
                rate, exact = _rate(_receive_seconds(recv[n])), True
            else:
                span = 0.0 if start is None else end - start
                rate, exact = (info.msgcount / span if span > 0 and info.msgcount >= 2 else None), False
            topics.append(TopicSummary(n, msgtype, int(info.msgcount), rate, exact, reads_as))
        tf = [n for n in readable if bag.topics[n].msgtype in TF_TYPES and bag.topics[n].msgcount]
        frames, roots = (), ()
        if tf:
            tree = _read_tree(bag, tf)
            rows = []
            children = {}
            for child, parents in tree.by_child.items():
                for parent, kinds in parents.items():
                    children.setdefault(parent, []).append(child)
            all_children = set(tree.by_child)
            roots = tuple(sorted(f for f in tree.frames if f not in all_children))

            def visit(frame, depth, seen):
                for child in sorted(children.get(frame, [])):
                    if child in seen:
                        continue
                    seen.add(child)
                    kinds = tree.by_child[child][frame]
                    for link in (kinds.get("dynamic"), kinds.get("static")):
                        if link is not None:
                            rate = None if link.static else _rate(_seconds(link.sec, link.nsec))
                            rows.append(FrameSummary(child, frame, link.topic, link.static, len(link.sec), rate,
                                                     depth))
                    visit(child, depth + 1, seen)

            seen = set()
            for root in roots:
                visit(root, 1, seen)
            # Frames in a loop (no root) are listed too, so that nothing of the bag is hidden.
            for child in sorted(all_children - seen):
                seen.add(child)
                for parent, kinds in tree.by_child[child].items():
                    for link in kinds.values():
                        rows.append(FrameSummary(child, parent, link.topic, link.static, len(link.sec),
                                                 None if link.static else _rate(_seconds(link.sec, link.nsec)), 1))
            frames = tuple(rows)
        return BagSummary(os.fspath(path), bag.kind, start, end, count, tuple(topics), frames, roots)
