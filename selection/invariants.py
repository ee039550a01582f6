"""Screw invariants of rigid motions (:mod:`axxb_cv.invariants`), as the selection package uses them."""
from axxb_cv.invariants import (NEAR_PI_TOLERANCE, PURE_TRANSLATION_ANGLE, ScrewInvariants, gaps_of,
                                invariant_gaps, screw_invariants, screw_parts)

__all__ = ["ScrewInvariants", "screw_invariants", "invariant_gaps", "PURE_TRANSLATION_ANGLE",
           "NEAR_PI_TOLERANCE", "screw_parts", "gaps_of"]
