"""The selectors' common contract: scikit-learn's estimator with ``get_support``.

``__init__`` only stores its arguments, ``fit`` validates them and returns ``self``, fitted
attributes end in ``_``; ``get_params``, ``set_params``, ``repr`` and ``sklearn.base.clone``
come from :class:`sklearn.base.BaseEstimator`.  :func:`axxb_cv.calibrate_hand_eye` accepts any
object with ``fit(A, B)`` and ``get_support()`` as ``select=``.
"""
from __future__ import annotations

import numpy as np
from sklearn.base import BaseEstimator

__all__ = ["MotionSelector"]


class MotionSelector(BaseEstimator):
    """scikit-learn's ``get_support`` contract for estimators whose ``fit(A, B)`` keeps motions.

    Subclasses implement ``_get_support_mask()`` -> bool ``(m,)`` over the motions given to
    ``fit``.  A selector that also sets ``inlier_mask_`` declares its choice an inlier /
    outlier verdict (RANSAC), which lets :func:`axxb_cv.calibrate_hand_eye` drop the poses
    most of whose motions are outliers.  (scikit-learn's own ``SelectorMixin`` selects
    feature columns and adds ``transform``, which has no meaning for motions.)
    """

    def get_support(self, indices: bool = False) -> np.ndarray:
        """The motions kept, as scikit-learn's ``SelectorMixin.get_support``.

        Parameters
        ----------
        indices : bool, default False
            Return indices instead of a mask.

        Returns
        -------
        ndarray of bool, shape (m,), or ndarray of int, shape (k,)
            Over the ``m`` motions given to ``fit``: the mask of those kept, or their indices
            in increasing order.
        """
        mask = np.asarray(self._get_support_mask(), dtype=bool)
        return np.flatnonzero(mask) if indices else mask

    def _get_support_mask(self) -> np.ndarray:  # pragma: no cover - the subclass's job
        raise NotImplementedError
