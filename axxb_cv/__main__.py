"""Calibrate a recording stored as JSON and print X, the residuals and the diagnostics.

Usage: ``python -m axxb_cv RECORDING.json [--method maximum_likelihood] [--setup eye_in_hand|eye_to_hand]``

The JSON holds ``T_gripper2base`` and ``T_target2cam`` (lists of 4x4 nested lists), and
optionally ``setup`` and ``X_true`` (as written by ``sample_data/generate.py``).

Exit codes: 0 success, 1 calibration failure, 2 bad input, the rule of every command of
the package; :mod:`axxb_cv.exit_codes` says what each one means here.
"""
from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from . import geometry as geo
from ._api import calibrate_hand_eye
from .errors import HandEyeError, HandEyeWarning, InvalidInputError
from ._warning_context import ignored_warnings
from .exit_codes import EXIT_BAD_INPUT, EXIT_FAILURE, EXIT_OK

# The exit codes are re-exported: axxb_cv.exit_codes defines them.
__all__ = ["main", "EXIT_OK", "EXIT_FAILURE", "EXIT_BAD_INPUT"]

PROG = "python -m axxb_cv"


def _error(text):
    print(f"{PROG}: error: {text}", file=sys.stderr)


def _x_true(data, path):
    """``X_true`` as a (4, 4) array, or None when absent; InvalidInputError when malformed."""
    if "X_true" not in data:
        return None
    try:
        X = np.asarray(data["X_true"], dtype=float)
    except (TypeError, ValueError):
        X = None
    if X is None or X.shape != (4, 4) or not np.all(np.isfinite(X)):
        raise InvalidInputError(f"{path}: 'X_true' is not a finite 4x4 matrix (nested lists of numbers)")
    return X


def main(argv=None) -> int:
    """Run the command with ``argv`` (default ``sys.argv[1:]``); returns the exit code (module notes)."""
    parser = argparse.ArgumentParser(prog=PROG, description=__doc__.splitlines()[0],
                                     epilog="Exit codes: 0 success, 1 calibration failure, 2 bad input.")
    parser.add_argument("recording", help="JSON file with T_gripper2base and T_target2cam")
    parser.add_argument("--method", default="maximum_likelihood",
                        help="method name (default: maximum_likelihood, as calibrate_hand_eye)")
    parser.add_argument("--setup", choices=["eye_in_hand", "eye_to_hand"],
                        help="overrides the file's 'setup' (default: eye_in_hand)")
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse has printed the usage and the error (or the help)
        return exc.code if isinstance(exc.code, int) else EXIT_BAD_INPUT
    path = args.recording
    try:
        with open(path, encoding="utf-8") as f:
            data = json.load(f)
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        _error(f"cannot read {path}: {exc}")
        return EXIT_BAD_INPUT
    try:
        if not isinstance(data, dict):
            raise InvalidInputError(f"{path}: the JSON is a {type(data).__name__}; expected an object with "
                                    "'T_gripper2base' and 'T_target2cam'")
        missing = [k for k in ("T_gripper2base", "T_target2cam") if k not in data]
        if missing:
            raise InvalidInputError(f"{path} has no {' and no '.join(map(repr, missing))}; expected lists of "
                                    "4x4 nested lists")
        setup = args.setup or data.get("setup", "eye_in_hand")
        X_true = _x_true(data, path)
        try:
            # The diagnostics are printed below, once: not also as Python warnings on stderr.
            with ignored_warnings(HandEyeWarning):
                result = calibrate_hand_eye(data["T_gripper2base"], data["T_target2cam"],
                                            method=args.method, setup=setup)
        except TypeError as exc:  # the validation's answer to e.g. a string where poses belong
            raise InvalidInputError(f"{path}: {exc}") from exc
    except InvalidInputError as exc:
        _error(str(exc))
        return EXIT_BAD_INPUT
    except HandEyeError as exc:
        _error(f"calibration failed: {exc}")
        return EXIT_FAILURE
    frame = "cam2gripper" if setup == "eye_in_hand" else "cam2base"
    np.set_printoptions(precision=6, suppress=True)
    print(f"{path}: {setup}, method {result.method}, {result.n_motions} motions")
    print(f"X = {frame}:")
    print(result.X)
    print(f"translation = {result.t}")
    print(f"rotation vector = {geo.so3_log(result.R)} rad")
    print(f"residuals: RMS rotation {result.rms_rotation_deg:.4f} deg, "
          f"RMS translation {result.rms_translation:.6g}")
    if X_true is not None:
        print(f"error vs X_true: {geo.rotation_distance_deg(result.R, X_true[:3, :3]):.4f} deg, "
              f"{np.linalg.norm(result.t - X_true[:3, 3]):.6g}")
    for note in result.diagnostics:
        print(f"warning: {note}")
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
