"""Checks of a hand and an eye stream before pairing: timestamps in the wrong unit, swapped streams.

Two mistakes give no error of their own downstream, or a misleading one:

- **A time column in another unit.**  A nanosecond file read as seconds makes a stream
  whose rate is 1e-7 Hz, and two files in different units do not overlap at any offset
  (the error then names the offset range, not the unit).  :func:`stream_warnings` looks at
  the first stamp (Unix epoch time is 1.7e9 in seconds, 1.7e12 in milliseconds, 1.7e15 in
  microseconds, 1.7e18 in nanoseconds in 2024) and at the rates (a pose stream runs at
  :data:`PLAUSIBLE_RATE_HZ`), and says which time scale brings a stream back to seconds.
- **Swapped streams.**  Calibrating with the camera's poses as the hand and the robot's as
  the eye is a consistent problem: it has an exact solution, the residuals are small and
  the batch cross-check agrees, yet X is not the hand-eye transform (it is the fixed
  transform of the swapped problem, unrelated to where the camera sits on the flange).  Only the
  rates tell: robots log their pose at 100-1000 Hz, cameras and trackers at 15-60 Hz, so a
  hand stream :data:`SWAP_RATE_RATIO` times slower than the eye stream is reported as
  probably swapped.

The messages are :class:`~axxb_cv.association.options.HintedText`: the library spelling
(``time_scale=1e-9``) for Python callers, flags (``--eye-time-scale 1e-9``) for the command line.
"""
from __future__ import annotations

import math

from .options import HintedText, cli_only, hint, hinted, library_only
from axxb_cv.streams import PoseStream

__all__ = ["stream_warnings", "time_unit_warnings", "swapped_streams_warning", "PLAUSIBLE_RATE_HZ",
           "SWAP_RATE_RATIO"]

#: Median rates (Hz) of real pose streams: a slow tracker to a fast robot controller, with
#: room on both sides.  Outside it, the time column is taken to be in another unit.
PLAUSIBLE_RATE_HZ = (2.0, 20_000.0)
#: A hand stream slower than the eye stream by more than this factor is reported as
#: probably swapped.  Robots at 100-1000 Hz and cameras at 15-60 Hz make the hand 1.7 to 67
#: times faster (1.67 on the ETH recording, a 50 Hz arm and a 30 Hz camera), so the same
#: files swapped give a hand 0.6 times as fast or slower: 1.5 sits between the two.
SWAP_RATE_RATIO = 1.5
# |first stamp| from which a stream is taken for Unix epoch time in some unit: 1e9 s is
# September 2001, and 1e9 units of ms, us or ns are too short an epoch to start a recording.
_EPOCH_MIN = 1e9
_UNITS = {1.0: "seconds", 1e-3: "milliseconds", 1e-6: "microseconds", 1e-9: "nanoseconds"}
# A rate that has to be changed is brought near this one when the other stream's is no guide.
_TYPICAL_RATE_HZ = 100.0


def _unit_name(seconds_per_unit: float) -> str:
    for value, name in _UNITS.items():
        if math.isclose(seconds_per_unit, value, rel_tol=1e-9):
            return name
    return f"units of {seconds_per_unit:g} s"


def _plausible(rate: float) -> bool:
    return PLAUSIBLE_RATE_HZ[0] <= rate <= PLAUSIBLE_RATE_HZ[1]


def _epoch_factor(stream: PoseStream):
    """Seconds per current unit if the first stamp is Unix epoch time in ms, us or ns; else None."""
    start = abs(stream.start)
    if start < _EPOCH_MIN:
        return None
    k = math.floor((math.log10(start) - 9.0) / 3.0)  # 0 s, 1 ms, 2 us, 3 ns
    return 10.0 ** (-3 * k) if 1 <= k <= 3 else None


def _rate_factor(stream: PoseStream, other_rate: float | None):
    """A power of 1000 to multiply the stream's times by so its rate is plausible; None if it is."""
    rate = stream.rate
    if not math.isfinite(rate) or rate <= 0 or _plausible(rate):
        return None
    target = other_rate if other_rate is not None else _TYPICAL_RATE_HZ
    best = None
    for n in range(-4, 5):
        factor = 10.0 ** (3 * n)  # times multiplied by factor -> rate divided by it
        fixed = rate / factor
        if n and _plausible(fixed):
            distance = abs(math.log10(fixed / target))
            if best is None or distance < best[0]:
                best = (distance, factor)
    return None if best is None else best[1]


def time_unit_warnings(hand: PoseStream, eye: PoseStream, *, hand_time_scale=1.0, eye_time_scale=1.0) -> list:
    """Warnings for streams whose time column is probably not in the unit it was read in.

    Parameters
    ----------
    hand, eye : PoseStream
        As read (times already multiplied by their time scale).
    hand_time_scale, eye_time_scale : float
        The ``time_scale`` each file was read with; the suggested value is relative to it.

    Returns
    -------
    list of HintedText
        Of kind ``"time_unit"``, each naming the stream, what its stamps or rate look like
        and the ``time_scale`` to read it with (one ``time_scale`` for both when both need
        the same); empty when both look like seconds.
    """
    scales = {"hand": float(hand_time_scale), "eye": float(eye_time_scale)}
    streams = {"hand": hand, "eye": eye}
    fixes = {}  # role -> (new time scale, why)
    for role, stream in streams.items():
        other = streams["eye" if role == "hand" else "hand"]
        read_as = _unit_name(scales[role])
        factor = _epoch_factor(stream)
        # Epoch-like stamps name the unit only if the rate agrees: nanoseconds since boot
        # can reach 3.6e12 (one hour), which as epoch time would be milliseconds.
        if factor is not None and _plausible(stream.rate / factor):
            new = float(f"{scales[role] * factor:.12g}")
            why = f"its stamps look like Unix epoch time in {_unit_name(new)} ({stream.start:.3g}), not {read_as}"
            if _epoch_factor(other) is None and abs(other.start) >= _EPOCH_MIN:
                why += f", while those of {other.name} look like epoch seconds ({other.start:.3g})"
        else:
            other_rate = other.rate if _plausible(other.rate) else None
            factor = _rate_factor(stream, other_rate)
            if factor is None:
                continue
            new = float(f"{scales[role] * factor:.12g}")
            why = (f"read as {read_as}, it runs at {stream.rate:.3g} Hz, which no pose stream does "
                   f"({stream.rate / other.rate:.3g} times the rate of {other.name})")
        fixes[role] = (new, why)
    if not fixes:
        return []
    if set(fixes) == {"hand", "eye"} and fixes["hand"][0] == fixes["eye"][0] and scales["hand"] == scales["eye"]:
        new = fixes["hand"][0]
        return [hinted(f"the time columns of both files are probably in {_unit_name(new)}: {hand.name}: "
                       f"{fixes['hand'][1]}; {eye.name}: {fixes['eye'][1]}; ",
                       library_only("read them with "), cli_only("add "), hint("time_scale", new), kind="time_unit")]
    return [hinted(f"the time column of the {role} stream ({streams[role].name}) is probably in {_unit_name(new)}: "
                   f"{why}; ", library_only("read it with "), cli_only("add "), hint("time_scale", new, stream=role),
                   kind="time_unit")
            for role, (new, why) in fixes.items()]


def swapped_streams_warning(hand: PoseStream, eye: PoseStream) -> HintedText | None:
    """A warning of kind ``"swapped_streams"`` when the hand stream is much slower than the eye's; else None."""
    if not (hand.rate > 0 and eye.rate > 0) or hand.rate * SWAP_RATE_RATIO >= eye.rate:
        return None
    return hinted(
        "the hand and eye streams are probably swapped: ", f"the hand stream ({hand.name}) runs at "
        f"{hand.rate:.4g} Hz, {eye.rate / hand.rate:.3g} times slower than the eye stream ({eye.name}) at "
        f"{eye.rate:.4g} Hz, while robots log their pose at 100-1000 Hz and cameras at 15-60 Hz. Swapped "
        "streams give a consistent X, small residuals and a cross-check that agrees, but that X is not the "
        "hand-eye transform. Pass the robot's "
        "gripper2base poses as ", hint("hand"), " and the sensor's poses as ", hint("eye"),
        cli_only(" (the robot's file comes first)"), "; if the hand stream really is the slower one, ignore this",
        kind="swapped_streams")


def stream_warnings(hand: PoseStream, eye: PoseStream, *, hand_time_scale=1.0, eye_time_scale=1.0) -> list:
    """Everything :mod:`association.checks` finds wrong with two streams, as a list of HintedText.

    Time-unit warnings first (:func:`time_unit_warnings`); the swapped-streams warning
    (:func:`swapped_streams_warning`) only when the units look right, since rates in the
    wrong unit say nothing about which stream is which.
    """
    out = time_unit_warnings(hand, eye, hand_time_scale=hand_time_scale, eye_time_scale=eye_time_scale)
    if not out:
        swapped = swapped_streams_warning(hand, eye)
        if swapped is not None:
            out.append(swapped)
    return out
