"""Helpers shared by the test modules: errors of a transform against a reference, and motions.

The tests are not a package: pytest's default (prepend) import mode puts ``tests/`` on
``sys.path``, so this module is imported by its name, ``axxb_testing`` -- a name of this
project's own, so that it cannot shadow an installed distribution.

Errors of a 4x4 transform ``X`` against a reference ``X_ref``, the convention of every test:

* rotation: the geodesic angle between the rotation blocks, in degrees;
* translation: ``|t - t_ref|`` in the unit of the inputs, or divided by ``|t_ref|``
  (``relative=True``; a unit-free error for scenes whose lever arm is drawn at random).
"""
from __future__ import annotations

import numpy as np

from axxb_cv import geometry as geo

__all__ = ["transform_errors", "assert_transform_close", "relative_motions", "ETH_REFERENCE"]


def transform_errors(X, X_ref, *, relative=False):
    """``(rotation_deg, translation)`` errors of ``X`` against ``X_ref`` (both 4x4).

    ``translation`` is ``|t - t_ref|`` in the inputs' unit, or ``|t - t_ref| / |t_ref|``
    with ``relative=True``.  Both are Python floats (``nan`` for a non-finite ``X``).
    """
    X = np.asarray(X, dtype=float)
    X_ref = np.asarray(X_ref, dtype=float)
    rot = float(geo.rotation_distance_deg(X[:3, :3], X_ref[:3, :3]))
    trans = float(np.linalg.norm(X[:3, 3] - X_ref[:3, 3]))
    if relative:
        trans /= float(np.linalg.norm(X_ref[:3, 3]))
    return rot, trans


def assert_transform_close(X, X_ref, *, rot_deg, trans=None, rel_trans=None, msg=""):
    """Assert that ``X`` is within ``rot_deg`` degrees of ``X_ref`` and within the given
    translation bounds: ``trans`` absolute (the inputs' unit), ``rel_trans`` relative to
    ``|t_ref|``; either, both or neither (rotation only).  The bounds are strict (``<``).
    """
    rot, err_t = transform_errors(X, X_ref)
    failures = []
    if not rot < rot_deg:
        failures.append(f"rotation {rot:.3g} deg (bound {rot_deg:g})")
    if trans is not None and not err_t < trans:
        failures.append(f"translation {err_t:.3g} (bound {trans:g})")
    if rel_trans is not None:
        rel = err_t / float(np.linalg.norm(np.asarray(X_ref, dtype=float)[:3, 3]))
        if not rel < rel_trans:
            failures.append(f"relative translation {rel:.3g} (bound {rel_trans:g})")
    assert not failures, "; ".join(failures) + (f" [{msg}]" if msg else "")


def relative_motions(scene, pairs="all"):
    """Explicit motions ``A_ij = inv(H_j) H_i``, ``B_ij = C_j inv(C_i)`` of a synthetic scene.

    ``H`` is gripper2base eye-in-hand and base2gripper eye-to-hand (``scene.setup``), ``C``
    is target2cam, so that ``A X = X B`` in both setups.  ``pairs``: ``"all"`` (i < j),
    ``"consecutive"`` (j = i + 1) or an ``(m, 2)`` array of ``(i, j)``.
    """
    H, C = scene.T_gripper2base, scene.T_target2cam
    if scene.setup == "eye_to_hand":
        H = geo.se3_inverse(H)
    if isinstance(pairs, str):
        if pairs == "all":
            i, j = np.triu_indices(len(H), k=1)
        elif pairs == "consecutive":
            i = np.arange(len(H) - 1)
            j = i + 1
        else:
            raise ValueError(f"pairs={pairs!r}: expected 'all', 'consecutive' or an (m, 2) array")
    else:
        i, j = np.asarray(pairs).T
    return geo.se3_inverse(H[j]) @ H[i], C[j] @ geo.se3_inverse(C[i])


#: The ETH recording's reference X (``tests/data/ethz_robot_arm_real_streams``,
#: EXPECTED.txt): OpenCV's PARK at dt = -0.02 s on every 15th camera sample.
ETH_REFERENCE = geo.make_transform(geo.so3_exp(np.array([-1.40779, 0.862169, -0.85129])),
                                   np.array([0.000519, -0.017717, 0.004897]))
