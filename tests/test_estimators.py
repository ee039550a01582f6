"""The estimators follow scikit-learn's contract: parameters in, fitted state out with ``_``."""
from __future__ import annotations

import numpy as np
import pytest
from sklearn.base import BaseEstimator, clone

import axxb_cv
from axxb_cv.selection import DualQuaternionRANSAC, InformationSelector, VectorQuantizationSelector
from axxb_cv.synthetic import continuous_trajectory, random_scene


@pytest.mark.parametrize("make", [
    lambda: DualQuaternionRANSAC(max_trials=200, random_state=1),
    lambda: VectorQuantizationSelector(12, random_state=1),
    lambda: InformationSelector(12, random_state=1),
    lambda: axxb_cv.OnlineHandEye("gradient", iterations=20),
])
def test_clone_get_params_set_params(make):
    est = make()
    assert isinstance(est, BaseEstimator)
    params = est.get_params()
    twin = clone(est)
    assert type(twin) is type(est) and twin.get_params() == params
    assert twin.set_params(random_state=7) is twin and twin.random_state == 7
    assert est.random_state == params["random_state"]           # the original is untouched
    # scikit-learn's set_params: an unknown name is a ValueError naming the valid ones.
    with pytest.raises(ValueError, match="Invalid parameter 'not_a_parameter'"):
        est.set_params(not_a_parameter=1)
    assert type(est).__name__ in repr(est)


def test_selectors_report_what_they_keep_as_get_support():
    scene = random_scene(12, rotation_noise=1e-3, translation_noise=1e-3, random_state=5)
    G, C = scene.T_gripper2base, scene.T_target2cam
    A = np.linalg.inv(G[1:]) @ G[:-1]
    B = C[1:] @ np.linalg.inv(C[:-1])
    ransac = DualQuaternionRANSAC(random_state=0).fit(A, B)
    np.testing.assert_array_equal(ransac.get_support(), ransac.inlier_mask_)
    np.testing.assert_array_equal(ransac.get_support(indices=True), np.flatnonzero(ransac.inlier_mask_))

    G, C, _ = continuous_trajectory(300, random_state=2)
    A = np.linalg.inv(G[10:]) @ G[:-10]
    B = C[10:] @ np.linalg.inv(C[:-10])
    vq = VectorQuantizationSelector(8, random_state=0).fit(A, B)
    mask = vq.get_support()
    assert mask.shape == (len(A),) and mask.sum() == len(vq.selected_)
    np.testing.assert_array_equal(np.flatnonzero(mask), np.sort(vq.selected_))
