"""Write the project's sample recordings (seeded, deterministic).

Run from anywhere:  ``python sample_data/generate.py``

Writes, next to this script:

- ``eye_in_hand.json``: 20 stations, camera on the gripper, X_true = cam2gripper;
- ``eye_to_hand.json``: 20 stations, fixed camera, X_true = cam2base.

Both are in metres, with camera measurement noise of 0.1 deg (standard deviation of
each rotation-vector component) and 0.5 mm (each translation component); the robot
poses are exact.  ``T_gripper2base`` is always the real gripper2base (for cv2 in the
eye-to-hand case, invert it to base2gripper first).  Floats are written with full
precision (``repr``), so the files load back bit-exact.
"""
from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np

from axxb_cv.synthetic import random_scene

HERE = Path(__file__).resolve().parent

SEED = 20240517
N_POSES = 20
ROTATION_NOISE_DEG = 0.1
TRANSLATION_NOISE_M = 0.0005
MAX_ANGLE_DEG = 35.0

X_MEANING = {"eye_in_hand": "cam2gripper", "eye_to_hand": "cam2base"}


def make_recording(setup: str, seed: int) -> dict:
    """One recording as a JSON-ready dict (4x4 nested lists, metres)."""
    scene = random_scene(
        N_POSES,
        setup=setup,
        rotation_noise=np.deg2rad(ROTATION_NOISE_DEG),
        translation_noise=TRANSLATION_NOISE_M,
        max_angle_deg=MAX_ANGLE_DEG,
        scale=1.0,
        random_state=seed,
    )
    return {
        "setup": setup,
        "units": "m",
        "description": (
            f"Synthetic {setup.replace('_', '-')} recording written by sample_data/generate.py "
            f"(axxb_cv.synthetic.random_scene, seed {seed}). T_gripper2base: real gripper2base "
            "poses (exact). T_target2cam: target poses in the camera frame with noise "
            f"{ROTATION_NOISE_DEG} deg / {TRANSLATION_NOISE_M * 1000:g} mm per component. "
            f"X_true: the true {X_MEANING[setup]}."
        ),
        "seed": seed,
        "noise": {"rotation_deg": ROTATION_NOISE_DEG, "translation_m": TRANSLATION_NOISE_M},
        "X_meaning": X_MEANING[setup],
        "T_gripper2base": scene.T_gripper2base.tolist(),
        "T_target2cam": scene.T_target2cam.tolist(),
        "X_true": scene.X_true.tolist(),
    }


def to_json(data: dict) -> str:
    """JSON text with one matrix row per line.

    ``json`` writes floats with ``repr()`` (the shortest string that round-trips
    exactly); only the whitespace inside the innermost lists is collapsed here.
    """
    text = json.dumps(data, indent=1)
    text = re.sub(r"\[\s+([^\[\]{}]+?)\s+\]",
                  lambda m: "[" + ", ".join(v.strip() for v in m.group(1).split(",")) + "]", text)
    return text + "\n"


def main() -> None:
    # Two different seeds so the two recordings are unrelated scenes.
    for offset, setup in enumerate(("eye_in_hand", "eye_to_hand")):
        data = make_recording(setup, SEED + offset)
        path = HERE / f"{setup}.json"
        path.write_text(to_json(data), encoding="utf-8")
        print(f"wrote {path.name}: {N_POSES} poses, X_true ({X_MEANING[setup]}) =")
        print(np.array2string(np.array(data["X_true"]), precision=6, suppress_small=True))


if __name__ == "__main__":
    main()
