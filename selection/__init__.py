"""Which motions to use for hand-eye calibration.

- :class:`DualQuaternionRANSAC`: robust estimation with the dual-quaternion method on minimal
  samples, screw-invariant pre-filtering and an adaptive number of trials (Schmidt, Vogt &
  Niemann 2003); ``fit_poses`` also flags outlier poses; with known pose pairs the thresholds
  follow the index gap, for poses that drift (visual odometry).
- :class:`VectorQuantizationSelector`: for long recordings, motions from clusters of rotation
  axes (Schmidt & Niemann 2008) chosen by X's predicted error;
  :func:`axxb_cv.selection._vector_quantization.candidate_motions` forms the candidates.
- :class:`InformationSelector`: for the same candidates, the motions that carry the most
  information about X, a greedy D-optimal design on the linearised ``A X = X B`` equations.

  The two run one pipeline (screening, k-means cells of the axes, a pool of each cell's
  largest rotations, a greedy choice; :mod:`axxb_cv.selection._pipeline`) and differ by the
  criterion of the greedy choice.
- :func:`diagnose`: what a set of motions can and cannot determine, in plain language.
- The screw invariants of motions (rotation angle and pitch, which ``A = X B X^-1`` keeps) are
  :func:`axxb_cv.invariants.screw_invariants`.

The selectors are scikit-learn estimators (:class:`sklearn.base.BaseEstimator`: ``fit``
returns ``self``, ``get_params``/``set_params``, ``clone``) with ``SelectorMixin``'s
``get_support()``, so ``axxb_cv.calibrate_hand_eye(select=...)`` takes them, or their names
``"ransac"``, ``"vq"`` and ``"info"``.  This package builds on :mod:`axxb_cv`; the core never
imports it.  Simulated data for trying them are in :mod:`axxb_cv.synthetic`.
"""
from ._diagnostics import MotionDiagnosis, diagnose
from ._information import InformationSelector
from ._ransac import DualQuaternionRANSAC
from ._vector_quantization import VectorQuantizationSelector

__all__ = [
    "DualQuaternionRANSAC", "VectorQuantizationSelector", "InformationSelector", "diagnose",
    "MotionDiagnosis",
]
