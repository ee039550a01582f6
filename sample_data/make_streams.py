"""Write the sample pose streams ``hand_stream.csv`` and ``eye_stream.csv`` (seeded, reproducible).

One minute of a synthetic eye-in-hand session from :func:`axxb_cv.synthetic.simulate_streams`:
the robot logs gripper2base at 100 Hz on its clock, a camera on the gripper logs target2cam
at 30 Hz on another clock that runs ``DELTA`` seconds behind (the README's convention: the eye sample
stamped ``t`` was taken at hand time ``t + DELTA``), with 0.5 ms timestamp jitter, 5 % of
the samples of each stream dropped, a 2 s gap in the eye stream (the target lost) and pose
noise of 0.1 deg / 0.5 mm per axis on both streams.  Timestamps are Unix epoch seconds.

Usage, from the repository root::

    python sample_data/make_streams.py            # rewrites both CSV files next to this script
    python sample_data/make_streams.py --check    # only verifies that the files are up to date

The truth (offset and X) is printed and recorded in ``sample_data/STREAMS.md``.

File layout: the project's CSV pose format (``association.read_poses``): ``#`` comment
lines, a header ``t,x,y,z,qx,qy,qz,qw``, then one pose per line, positions in metres,
quaternions Hamilton scalar-last with ``qw >= 0``.  Fewer digits than ``write_poses``'
round-trip ``%.17g`` keep each file under 0.5 MB: 1 us in time, 1 um in position and
1e-7 in the quaternion are far below the simulated noise (0.1 deg is 9e-4 in a
quaternion component, 0.5 mm in position).
"""
from __future__ import annotations

import argparse
import io
import sys
from pathlib import Path

import numpy as np

# Runnable as a plain script from a source checkout: the repository root on the path.

from axxb_cv import geometry as geo
from axxb_cv.synthetic import simulate_streams

SEED = 20240605
#: Seconds; the eye sample stamped t was taken at hand time t + DELTA.
DELTA = 1.234
DURATION = 60.0
HAND_RATE = 100.0
EYE_RATE = 30.0
#: Hand timestamp of the session's start (2024-06-10 06:13:20 UTC): real logs carry epoch times.
HAND_TIME_ORIGIN = 1_718_000_000.0

HERE = Path(__file__).resolve().parent
HAND_FILE = HERE / "hand_stream.csv"
EYE_FILE = HERE / "eye_stream.csv"

# Fixed decimals per column: t, x, y, z, qx, qy, qz, qw.
_FMT = ["%.6f"] * 4 + ["%.7f"] * 4


def make():
    """The two streams and the truth of the session (see the module notes)."""
    return simulate_streams(DURATION, hand_rate=HAND_RATE, eye_rate=EYE_RATE, delta=DELTA,
                            hand_time_origin=HAND_TIME_ORIGIN, random_state=SEED)


def stream_text(stream, what: str) -> str:
    """The CSV text of a stream: comment lines, header, rows (see the module notes)."""
    q = geo.quat_from_matrix(stream.T[:, :3, :3])  # (w, x, y, z) with w >= 0
    data = np.column_stack([stream.t, stream.positions, q[:, 1:], q[:, :1]])
    out = io.StringIO()
    out.write(f"# {what}; written by sample_data/make_streams.py (seed {SEED}); see sample_data/STREAMS.md\n")
    out.write("t,x,y,z,qx,qy,qz,qw\n")
    np.savetxt(out, data, fmt=_FMT, delimiter=",")
    return out.getvalue()


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true",
                        help="do not write; exit 1 if the files differ from what the generator gives")
    args = parser.parse_args(argv)
    hand, eye, truth = make()
    texts = {
        HAND_FILE: stream_text(hand, "gripper2base (hand clock, seconds; metres)"),
        EYE_FILE: stream_text(eye, "target2cam (eye clock, seconds; metres)"),
    }
    stale = [p.name for p, text in texts.items() if not p.is_file() or p.read_text(encoding="utf-8") != text]
    if args.check:
        if stale:
            print(f"out of date: {', '.join(stale)} (run python sample_data/make_streams.py)", file=sys.stderr)
            return 1
        print("sample streams are up to date")
        return 0
    for path, text in texts.items():
        path.write_text(text, encoding="utf-8", newline="\n")
        print(f"wrote {path.name}: {text.count(chr(10)) - 2} poses, {len(text) / 1e6:.2f} MB")
    np.set_printoptions(precision=6, suppress=True)
    print(f"true delta = {truth.delta:+.6f} s (eye stamp t = hand time t + delta)")
    print(f"eye gap (physical time since start) = [{truth.gap[0]:.3f}, {truth.gap[1]:.3f}] s")
    print("true X = cam2gripper:")
    print(truth.X)
    print(f"translation = {truth.X[:3, 3]} m")
    print(f"rotation vector = {geo.so3_log(truth.X[:3, :3])} rad")
    return 0


if __name__ == "__main__":
    sys.exit(main())
