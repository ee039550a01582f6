"""scikit-learn's estimator contract, without scikit-learn: parameters and selection masks.

:class:`EstimatorMixin` gives ``get_params`` / ``set_params`` / ``repr`` from the constructor's
signature (so ``sklearn.base.clone`` works), for classes whose ``__init__`` only stores its
arguments.  :class:`SelectorMixin` adds ``get_support`` (scikit-learn's ``SelectorMixin``
contract) for estimators that choose motions: :func:`axxb_cv.calibrate_hand_eye` accepts any
fitted-by-``fit(A, B)`` object with ``get_support()`` as ``select=``.
"""
from __future__ import annotations

import inspect

import numpy as np

from .errors import InvalidInputError

__all__ = ["EstimatorMixin", "SelectorMixin"]


class EstimatorMixin:
    """``get_params``, ``set_params`` and ``repr`` from the parameters of ``__init__``."""

    @classmethod
    def _param_names(cls) -> list[str]:
        return [p for p in inspect.signature(cls.__init__).parameters if p != "self"]

    def get_params(self, deep=True) -> dict:
        """The constructor parameters, as scikit-learn's ``BaseEstimator.get_params``."""
        return {name: getattr(self, name) for name in self._param_names()}

    def set_params(self, **params):
        """Set constructor parameters; unknown names raise :class:`InvalidInputError`."""
        valid = self._param_names()
        for name, value in params.items():
            if name not in valid:
                raise InvalidInputError(f"unknown parameter {name!r} for {type(self).__name__}; "
                                        f"expected one of {valid}")
            setattr(self, name, value)
        return self

    def __repr__(self) -> str:
        defaults = {p.name: p.default for p in inspect.signature(type(self).__init__).parameters.values()
                    if p.name != "self"}
        changed = [f"{k}={v!r}" for k, v in self.get_params().items() if v is not defaults[k]
                   and not (isinstance(v, (int, float, str)) and v == defaults[k])]
        return f"{type(self).__name__}({', '.join(changed)})"


class SelectorMixin(EstimatorMixin):
    """``get_support`` for estimators whose ``fit(A, B)`` chooses motions.

    Subclasses implement ``_get_support_mask()`` -> bool array ``(m,)`` over the motions given
    to ``fit``.  A selector that also sets ``inlier_mask_`` declares its choice an inlier /
    outlier verdict (RANSAC), which lets :func:`axxb_cv.calibrate_hand_eye` drop the poses most
    of whose motions are outliers (:func:`axxb_cv.outliers.outlier_poses`).
    """

    def get_support(self, indices: bool = False) -> np.ndarray:
        """The motions kept: a boolean mask ``(m,)``, or their indices with ``indices=True``."""
        mask = np.asarray(self._get_support_mask(), dtype=bool)
        return np.flatnonzero(mask) if indices else mask

    def _get_support_mask(self) -> np.ndarray:  # pragma: no cover - the subclass's job
        raise NotImplementedError
