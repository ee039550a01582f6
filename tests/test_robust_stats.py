"""The median of the checks and diagnostics is numpy's median, without numpy.ma."""
import math
import subprocess
import sys

import numpy as np
import pytest

from axxb_cv._robust_stats import mad_sigma, median


@pytest.mark.parametrize("n", [1, 2, 3, 10, 11, 1000])
def test_median_equals_numpys(n):
    x = np.random.default_rng(n).normal(size=n) * 10.0 ** np.random.default_rng(n).uniform(-5, 5)
    assert median(x) == np.median(x)
    assert median(x.reshape(-1, 1)) == np.median(x)


def test_median_of_nothing_or_with_nan_is_nan():
    assert math.isnan(median([]))
    assert math.isnan(median([1.0, np.nan, 3.0]))


def test_mad_sigma_is_the_gaussian_consistent_mad():
    x = np.random.default_rng(4).normal(3.0, 2.0, size=200001)
    assert mad_sigma(x, centre=np.median(x)) == pytest.approx(2.0, rel=0.01)
    assert mad_sigma([]) == 0.0


def test_a_calibration_does_not_import_numpy_ma():
    # numpy.median's NaN check imports numpy.ma (about 10 ms of a first call)
    # (the poses are built with the core's own geometry: the simulators use scipy, which
    # imports numpy.ma itself)
    code = ("import sys, numpy as np, axxb_cv\n"
            "from axxb_cv import geometry as geo\n"
            "rng = np.random.default_rng(0)\n"
            "G = geo.make_transform(geo.so3_exp(rng.normal(size=(10, 3))), rng.normal(size=(10, 3)))\n"
            "X = geo.make_transform(geo.so3_exp([0.3, -0.2, 0.1]), [0.05, 0.02, 0.1])\n"
            "Y = geo.make_transform(geo.so3_exp([1.0, 0.5, -0.3]), [0.5, 0.1, 0.2])\n"
            "C = geo.se3_inverse(X) @ geo.se3_inverse(G) @ Y\n"
            "C[:, :3, 3] += 1e-4 * rng.normal(size=(10, 3))\n"
            "axxb_cv.calibrate_hand_eye(G, C)\n"
            "print('numpy.ma' in sys.modules)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
