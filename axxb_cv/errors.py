"""The exceptions and warnings of axxb_cv.

Every error the library raises on purpose derives from :class:`HandEyeError`, which is a
``ValueError`` (so plain Python code can catch it) and, when OpenCV is installed, also a
``cv2.error`` (so code written for ``cv2.calibrateHandEye`` keeps catching it).  OpenCV is
not a dependency of the core: without it, :class:`HandEyeError` is a ``ValueError`` only.
"""
from __future__ import annotations

try:  # any OpenCV distribution the user has; never one we install over it
    from cv2 import error as _cv2_error
except ImportError:  # pragma: no cover - exercised by the CI step without OpenCV
    _BASES: tuple = (ValueError,)
else:
    _BASES = (_cv2_error, ValueError)

__all__ = ["HandEyeError", "InvalidInputError", "DegenerateMotionError", "HandEyeWarning"]


class HandEyeError(*_BASES):
    """Root of every error raised by axxb_cv (a ``cv2.error`` too when OpenCV is installed)."""


class InvalidInputError(HandEyeError):
    """An argument has the wrong shape, length, dtype or values (NaN, inf, not a rotation).

    The message names the argument, the index of the first bad element, what was
    expected and what came.
    """


class DegenerateMotionError(HandEyeError):
    """The motions cannot determine X with the chosen method.

    Raised, with the reason, for pure translations, rotation axes that are all
    parallel, rotations too small for the method, or too few informative motions;
    never an identity, a NaN or an arbitrary answer instead.
    """


class HandEyeWarning(UserWarning):
    """Something a user should know about an answer that is still returned.

    Issued through Python's :mod:`warnings` (and, from :func:`axxb_cv.calibrate_hand_eye`,
    also listed in ``result.diagnostics``): rotations projected from rounded files, a
    probable eye-to-hand mix-up, Tsai's 180-degree singularity, a loose relaxation.
    """
