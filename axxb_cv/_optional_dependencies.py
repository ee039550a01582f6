"""Optional dependencies: which extra provides what, and the error when one is missing.

The core install is numpy, scipy, scikit-learn and tqdm.  Features that need a heavy
library live behind an extra of the ``axxb-cv`` distribution; calling such a feature
without it raises :class:`~axxb_cv.errors.InvalidInputError` with the ``pip install``
line that brings it.
"""
from __future__ import annotations

import importlib.util

__all__ = ["EXTRAS", "has_extra", "require_extra", "install_line"]

#: extra name -> the importable modules it provides.
EXTRAS = {
    "opencv": ("cv2",),
    "convex": ("cvxpy", "clarabel"),
    "plot": ("matplotlib",),
    "kalman": ("filterpy",),
    "ros": ("rosbags",),
    "dask": ("dask", "distributed"),
}


def install_line(extra: str) -> str:
    """The command that installs ``extra``: ``pip install "axxb-cv[convex]"``."""
    return f'pip install "axxb-cv[{extra}]"'


def has_extra(extra: str) -> bool:
    """Whether every module of ``extra`` can be imported (found, not imported)."""
    return all(importlib.util.find_spec(name) is not None for name in EXTRAS[extra])


def require_extra(extra: str, feature: str) -> None:
    """Raise :class:`InvalidInputError` naming the install line when ``extra`` is missing.

    Parameters
    ----------
    extra : str
        A key of :data:`EXTRAS`.
    feature : str
        What the caller asked for, for the message (``"method 'polynomial'"``).
    """
    missing = [name for name in EXTRAS[extra] if importlib.util.find_spec(name) is None]
    if missing:
        from .errors import InvalidInputError

        raise InvalidInputError(
            f"{feature} needs the optional dependency {', '.join(missing)}, which is not "
            f"installed: {install_line(extra)}"
        )
