"""Write ``streams.bag``: the first 30 s of the sample streams as a ROS 1 bag of tf messages.

The hand stream (``hand_stream.csv``, gripper2base) becomes the ``/tf`` link ``base_link ->
tool0`` and the eye stream (``eye_stream.csv``, target2cam) the link ``camera_optical_frame ->
target``, each message stamped with the stream's own clock (header stamps, nanoseconds), as a
robot and a camera driver would publish them.  Needs the ``[ros]`` extra (rosbags).

Usage, from the repository root::

    python sample_data/make_bag.py            # rewrites streams.bag next to this script
    python sample_data/make_bag.py --check    # only verifies that it is up to date

Then::

    axxb-realign sample_data/streams.bag --list
    axxb-realign sample_data/streams.bag --hand-frames base_link,tool0 \\
        --eye-frames camera_optical_frame,target
"""
from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

from axxb_cv import geometry as geo
from axxb_cv.association import read_poses

HERE = Path(__file__).resolve().parent
BAG = HERE / "streams.bag"
#: Seconds of each stream written (from its first sample).
DURATION = 30.0
LINKS = {"hand_stream.csv": ("base_link", "tool0"), "eye_stream.csv": ("camera_optical_frame", "target")}


def _typestore():
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    ts = get_typestore(Stores.ROS1_NOETIC)
    # ROS 1 bags name tf2's message as ROS 2 does; Noetic's store of rosbags lacks it.
    ts.register(get_types_from_msg("geometry_msgs/TransformStamped[] transforms", "tf2_msgs/msg/TFMessage"))
    return ts


def _messages(ts):
    """``(ns, serialised TFMessage)`` of both links, in stamp order."""
    T = ts.types
    out = []
    for name, (parent, child) in LINKS.items():
        stream = read_poses(HERE / name)
        keep = stream.t <= stream.t[0] + DURATION
        # Integer nanoseconds of the microsecond stamps (exact).
        ns = np.round(stream.t[keep] * 1e6).astype(np.int64) * 1000
        q = geo.quat_from_matrix(stream.T[keep, :3, :3])     # (w, x, y, z)
        p = stream.T[keep, :3, 3]
        for k in range(len(ns)):
            sec, nsec = divmod(int(ns[k]), 1_000_000_000)
            header = T["std_msgs/msg/Header"](seq=k, stamp=T["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec),
                                              frame_id=parent)
            transform = T["geometry_msgs/msg/Transform"](
                translation=T["geometry_msgs/msg/Vector3"](x=p[k, 0], y=p[k, 1], z=p[k, 2]),
                rotation=T["geometry_msgs/msg/Quaternion"](x=q[k, 1], y=q[k, 2], z=q[k, 3], w=q[k, 0]))
            msg = T["tf2_msgs/msg/TFMessage"](transforms=[T["geometry_msgs/msg/TransformStamped"](
                header=header, child_frame_id=child, transform=transform)])
            out.append((int(ns[k]), ts.serialize_ros1(msg, "tf2_msgs/msg/TFMessage")))
    out.sort(key=lambda m: m[0])
    return out


def write(path: Path) -> None:
    from rosbags.rosbag1 import Writer

    ts = _typestore()
    with Writer(path) as writer:
        conn = writer.add_connection("/tf", "tf2_msgs/msg/TFMessage", typestore=ts)
        for ns, data in _messages(ts):
            writer.write(conn, ns, data)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--check", action="store_true", help="only check that streams.bag is up to date")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        fresh = Path(tmp) / "streams.bag"
        write(fresh)
        data = fresh.read_bytes()
    if args.check:
        same = BAG.exists() and BAG.read_bytes() == data
        print("streams.bag is up to date" if same else "streams.bag is out of date: run make_bag.py")
        return 0 if same else 1
    BAG.write_bytes(data)
    print(f"wrote {BAG.name} ({len(data)} bytes)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
