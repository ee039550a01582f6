"""Robot-world method constants and names, derived from the registry (:mod:`axxb_cv.registry`).

``CALIB_ROBOT_WORLD_HAND_EYE_<NAME>`` is the code of every built-in robot-world method:
OpenCV's own values for its two (``cv2.CALIB_ROBOT_WORLD_HAND_EYE_SHAH`` = 0, ``_LI`` = 1), 100
and up for ours, clear of OpenCV's range as the hand-eye constants beyond OpenCV's are
(:mod:`axxb_cv.constants`).  Every API that takes a robot-world method also takes its
lower-case name (``"shah"``, ``"dornaika_horaud"``).
"""
from __future__ import annotations

from .registry import ROBOT_WORLD_METHOD_NAMES, Problem, constant_name, method_name, methods

CALIB_ROBOT_WORLD_HAND_EYE_SHAH: int
CALIB_ROBOT_WORLD_HAND_EYE_LI: int
CALIB_ROBOT_WORLD_HAND_EYE_DORNAIKA_HORAUD: int
CALIB_ROBOT_WORLD_HAND_EYE_MAXIMUM_LIKELIHOOD: int

# The values come from the registry rows (the annotations above only name them for readers
# and type checkers); a method registered later gets no module constant, only its code.
_CONSTANTS = {constant_name(m): m.code for m in methods(Problem.ROBOT_WORLD)}
globals().update(_CONSTANTS)

__all__ = [*_CONSTANTS, "ROBOT_WORLD_METHOD_NAMES", "robot_world_method_name"]


def robot_world_method_name(method) -> str:
    """The lower-case name of a robot-world method given as a constant or a name.

    :func:`axxb_cv.registry.method_name` for ``problem="robot_world"``.

    Parameters
    ----------
    method : int or str
        ``CALIB_ROBOT_WORLD_HAND_EYE_SHAH`` (0), ``1``, ``"li"``, ``"LI"``,
        ``"CALIB_ROBOT_WORLD_HAND_EYE_DORNAIKA_HORAUD"``, ...

    Returns
    -------
    str
        ``"shah"``, ``"li"``, ``"dornaika_horaud"``, ``"maximum_likelihood"`` or a registered
        method's name.

    Raises
    ------
    InvalidInputError
        For an unknown method (``cv2.calibrateRobotWorldHandEye`` silently returns zero
        matrices there), listing the valid ones.
    """
    return method_name(method, Problem.ROBOT_WORLD)
