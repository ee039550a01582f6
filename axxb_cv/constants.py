"""Method constants and names, derived from the registry (:mod:`axxb_cv.registry`).

``CALIB_HAND_EYE_<NAME>`` is the code of every built-in method: OpenCV's own values for its
five (``cv2.CALIB_HAND_EYE_TSAI`` = 0 ... ``_DANIILIDIS`` = 4), 100 and up for the others, clear
of OpenCV's range.  Every API that takes a method also takes its lower-case name (``"park"``,
``"convex_kronecker"``).
"""
from __future__ import annotations

from .registry import METHOD_NAMES, method_name, methods

CALIB_HAND_EYE_TSAI: int
CALIB_HAND_EYE_PARK: int
CALIB_HAND_EYE_HORAUD: int
CALIB_HAND_EYE_ANDREFF: int
CALIB_HAND_EYE_DANIILIDIS: int
CALIB_HAND_EYE_SHIU_AHMAD: int
CALIB_HAND_EYE_CHOU_KAMEL: int
CALIB_HAND_EYE_KRONECKER: int
CALIB_HAND_EYE_NONLINEAR: int
CALIB_HAND_EYE_POLYNOMIAL: int
CALIB_HAND_EYE_CONVEX_KRONECKER: int
CALIB_HAND_EYE_CONVEX_DUAL_QUATERNION: int
CALIB_HAND_EYE_GRADIENT: int
CALIB_HAND_EYE_BATCH: int
CALIB_HAND_EYE_MAXIMUM_LIKELIHOOD: int

# The values come from the registry rows (the annotations above only name them for readers
# and type checkers); a method registered later gets no module constant, only its code.
_CONSTANTS = {f"CALIB_HAND_EYE_{m.name.upper()}": m.code for m in methods()}
globals().update(_CONSTANTS)

__all__ = [*_CONSTANTS, "METHOD_NAMES", "method_name"]
