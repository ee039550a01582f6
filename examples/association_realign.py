"""Asynchronous streams: estimate the clock offset, pair, calibrate, cross-check.

The bundled recording has a robot stream at 100 Hz and a camera stream at 30 Hz on clocks
1.234 s apart, with jitter, dropped frames and a gap (sample_data/STREAMS.md).
"""
from pathlib import Path

import numpy as np

from axxb_cv.association import crosscheck, read_poses, realign

data = Path(__file__).resolve().parent.parent / "sample_data"
hand = read_poses(data / "hand_stream.csv")      # gripper2base, robot clock
eye = read_poses(data / "eye_stream.csv")        # target2cam, camera clock

r = realign(hand, eye)
print(f"delta = {r.delta:+.4f} s (eye stamp t was taken at hand time t + delta), {r.n_pairs} pairs")
print("X (cam2gripper):\n", r.X.round(4))
check = crosscheck(r)
print("cross-check:", check.verdict)
assert abs(r.delta - 1.234) < 2e-3
assert check.agree
assert r.result.rms_rotation_deg < 1.0 and np.isfinite(r.X).all()
