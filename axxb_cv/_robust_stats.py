"""Medians for the robust scales of the checks and diagnostics.

:func:`numpy.median` checks for NaN through :mod:`numpy.ma`, whose import is most of a
first calibration's lazy imports.  The median here is :func:`numpy.partition`'s, with the
same value (the mean of the two middle values for an even count) and NaN for any NaN input.
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["median", "upper_quartile", "mad_sigma"]


def median(x) -> float:
    """The median of all values of ``x``, as :func:`numpy.median` gives it.

    Parameters
    ----------
    x : array_like
        Any shape; flattened.

    Returns
    -------
    float
        NaN for no values or when any value is NaN.
    """
    a = np.asarray(x, dtype=float).ravel()
    n = a.size
    if n == 0 or math.isnan(float(a.sum())):
        return math.nan
    k = n // 2
    if n % 2:
        return float(np.partition(a, k)[k])
    p = np.partition(a, (k - 1, k))
    return 0.5 * (float(p[k - 1]) + float(p[k]))


def upper_quartile(x) -> float:
    """The value a quarter of ``x`` reaches or exceeds: the ``ceil(3 n / 4)``-th smallest.

    Parameters
    ----------
    x : array_like
        Any shape; flattened.

    Returns
    -------
    float
        NaN for no values.
    """
    a = np.asarray(x, dtype=float).ravel()
    if a.size == 0:
        return math.nan
    k = max(-(-3 * a.size // 4) - 1, 0)
    return float(np.partition(a, k)[k])


def mad_sigma(x, centre: float = 0.0) -> float:
    """``1.4826 median(|x - centre|)``: the standard deviation of Gaussian values, robustly.

    Parameters
    ----------
    x : array_like
    centre : float

    Returns
    -------
    float
        0 for no values.
    """
    a = np.asarray(x, dtype=float)
    if a.size == 0:
        return 0.0
    return 1.4826 * median(np.abs(a - centre))
