"""The time offset between a hand stream and an eye stream: :func:`estimate_time_offset`.

Two clock models, one entry:

``model="offset"`` (default)
    One offset ``delta`` for the whole recording (the eye sample stamped ``t`` was taken at
    hand time ``t + delta``), found from the motion invariants by the search of
    :mod:`axxb_cv.association._offset_search`: a coarse FFT search over the whole admissible
    range, then a refinement well below the sampling periods, with the trust indicators
    (score, rival peak, standard error, warnings).  Its notes describe the method.
``model="offset+drift"``
    Clocks that also run at different rates: the line ``delta(t) = delta_0 + rate (t - t_0)``
    of :mod:`axxb_cv.association._clock`, fitted to the offsets the same search finds on
    segments of the recording.

The names of the search that callers use with it (:class:`TimeOffset`, :data:`CHANNELS`,
:data:`WARNING_KINDS`, :func:`default_window`, :func:`refine_near`) can be imported from here.
"""
from __future__ import annotations

from axxb_cv.errors import InvalidInputError
from axxb_cv.streams import PoseStream

from ._clock import fit_clock_drift
from ._offset_search import (CHANNELS, WARNING_KINDS, TimeOffset, _check_stream, _estimate_offset, default_window,
                            refine_near)

__all__ = ["TimeOffset", "estimate_time_offset", "refine_near", "check_clock_model", "default_window",
           "CLOCK_MODELS", "CHANNELS", "WARNING_KINDS"]

#: The clock models of :func:`estimate_time_offset` and :func:`axxb_cv.association.realign`.
CLOCK_MODELS = ("offset", "offset+drift")


def estimate_time_offset(hand: PoseStream, eye: PoseStream, *, max_offset: float = 20.0,
                         window: float | None = None, grid_step: float | None = None,
                         min_overlap: float = 0.3, xtol: float = 1e-5,
                         channels=CHANNELS, model: str = "offset") -> TimeOffset:
    """Estimate the clock offset ``delta`` between a hand stream and an eye stream.

    Parameters
    ----------
    hand : PoseStream
        The robot's poses (gripper2base or base2gripper: the invariants do not depend on
        which), hand clock.
    eye : PoseStream
        The sensor's poses (target2cam or cam2target, likewise), eye clock.
    max_offset : float
        The admissible range is ``[-max_offset, max_offset]`` seconds; the coarse search
        covers all of it.
    window : float, optional
        Window length ``w`` (seconds) of the windowed motions ``inv(T(t)) T(t + w)``.
        Default :func:`~axxb_cv.association._offset_search.default_window`: max(0.5 s, 8
        periods of the slower stream).
    grid_step : float, optional
        Step of the coarse grids (seconds).  Default: half the slower stream's median
        period (16.7 ms for a 30 Hz eye), or longer for recordings beyond
        :data:`~axxb_cv.association._offset_search.MAX_GRID_POINTS` steps.
    min_overlap : float
        Offsets at which fewer than this fraction of the shorter signal's valid samples
        overlap the other stream are not scored (little overlap gives spurious
        correlations).
    xtol : float
        Absolute tolerance (seconds) of the refinement.
    channels : sequence of str, default ("angle", "screw")
        The invariant signals to align (:mod:`~axxb_cv.association._offset_search`):
        ``("angle",)`` for an eye whose length scale is unknown or drifts, which only the
        screw channel sees.
    model : {"offset", "offset+drift"}
        ``"offset"``: one offset for the whole recording.  ``"offset+drift"``: clocks that
        also run at different rates, ``delta(t) = delta_0 + rate (t - t_0)`` with ``t`` on
        the eye clock and ``t_0`` the middle of the eye stream
        (:func:`axxb_cv.association._clock.fit_clock_drift`); the result's ``delta`` is
        ``delta_0`` and ``clock`` holds the fit.

    Returns
    -------
    TimeOffset

    Raises
    ------
    InvalidInputError
        Not PoseStreams, non-positive parameters, an unknown model, or no offset within
        ``max_offset`` at which the streams overlap enough; with the drift model, a
        recording too short to split into segments.
    DegenerateMotionError
        The invariant signals do not vary (no motion) so no offset can be told apart;
        with the drift model, fewer than 3 segments give an offset.

    Notes
    -----
    The coarse score is computed for every lag of the grids at once (FFT), which costs
    ``O(n log n)`` in the recording length; the refinement evaluates the continuous score
    at nine probes around the coarse peak, then in a bounded Brent search, on at most about
    :data:`~axxb_cv.association._offset_search.MAX_REFINE_MOTIONS` motions.
    ``tests/test_time_offset.py`` checks the accuracy of ``delta`` on simulated streams with
    jitter, dropped samples, a gap and pose noise, and ``benchmarks/bench_realign.py``
    measures it on an hour of streams.
    """
    hand = _check_stream(hand, "hand")
    eye = _check_stream(eye, "eye")
    check_clock_model(model)
    offset = _estimate_offset(hand, eye, max_offset=max_offset, window=window, grid_step=grid_step,
                              min_overlap=min_overlap, xtol=xtol, channels=channels)
    if model == "offset":
        return offset
    return fit_clock_drift(hand, eye, offset, xtol=xtol)


def check_clock_model(model) -> str:
    """``model`` if it is one of :data:`CLOCK_MODELS`, else :class:`InvalidInputError`."""
    if not isinstance(model, str) or model not in CLOCK_MODELS:
        raise InvalidInputError(f"clock model {model!r}; expected one of {CLOCK_MODELS}")
    return model
