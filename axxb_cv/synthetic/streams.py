"""Seeded synthetic asynchronous pose streams with a known time offset and X.

:func:`simulate_streams` plays one eye-in-hand session: a robot moves its gripper along a
smooth, non-repeating trajectory (sums of sinusoids of incommensurate frequencies in the
rotation vector and the position), the robot logs gripper2base at ``hand_rate`` Hz on
the hand clock, and a camera on the gripper logs the pose of a static target at
``eye_rate`` Hz on the eye clock.  The clocks differ by the offset ``delta`` of the README:
the eye sample stamped ``t`` was taken at hand time ``t + delta``; with ``clock_drift`` the
clocks also run at different rates, and the offset grows along the recording:
``delta(t) = delta + clock_drift (t - t_start)`` with ``t_start`` the eye stamp of the
session's start.  On top come timestamp jitter, dropped samples, a gap (the tracker
losing the target) and pose noise.

Geometry (eye-in-hand, the README's conventions): ``G(tau)`` gripper2base, ``X``
cam2gripper, ``Y`` target2base fixed, and the camera's target2cam
``C(tau) = inv(X) inv(G(tau)) Y``, so that ``G X C = Y`` at every physical time ``tau``.
Lengths are metres, angles radians unless a name ends in ``_deg``, times seconds.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import geometry as geo
from ..errors import InvalidInputError
from ..streams import PoseStream, check_eye_convention

__all__ = ["SimulationTruth", "simulate_streams"]

_GAP_IN = ("eye", "hand", "both", "none")


@dataclass(frozen=True, eq=False)
class SimulationTruth:
    """The ground truth of :func:`simulate_streams`.

    Attributes
    ----------
    delta : float
        Seconds: the eye sample stamped ``t`` was taken at hand time ``t + delta``; with a
        clock drift, the offset at the session's start (:meth:`delta_at` at
        ``eye_time_origin``).
    X : ndarray, shape (4, 4)
        cam2gripper.
    Y : ndarray, shape (4, 4)
        target2base.
    eye_convention : str
        What the eye stream holds: ``"target2cam"`` or ``"cam2target"``.
    gap : tuple of float or None
        ``(start, stop)`` of the gap in physical (hand-clock) time, or None.
    hand_time_origin : float
        Hand timestamp of physical time 0 (physical time ``tau`` is stamped
        ``hand_time_origin + tau`` by the hand clock, before jitter).
    clock_drift : float
        The eye clock's rate error, a fraction (1e-4 is 100 ppm): the offset grows by
        ``clock_drift`` seconds per second of the eye clock.
    """

    delta: float
    X: np.ndarray
    Y: np.ndarray
    eye_convention: str
    gap: tuple | None
    hand_time_origin: float
    _trajectory: tuple
    clock_drift: float = 0.0

    @property
    def eye_time_origin(self) -> float:
        """Eye timestamp of physical time 0 (before jitter): ``hand_time_origin - delta``."""
        return self.hand_time_origin - self.delta

    def delta_at(self, t) -> np.ndarray:
        """The true offset (seconds) at eye-clock times ``t``: the eye sample stamped ``t``
        (without its jitter) was taken at hand time ``t + delta_at(t)``."""
        t = np.asarray(t, dtype=float)
        return self.delta + self.clock_drift * (t - self.eye_time_origin)

    def gripper2base(self, tau) -> np.ndarray:
        """The exact, noise-free gripper2base ``(m, 4, 4)`` at physical times ``tau`` (seconds from the start)."""
        return _trajectory_poses(np.atleast_1d(np.asarray(tau, dtype=float)), self._trajectory)

    def target2cam(self, tau) -> np.ndarray:
        """The exact, noise-free target2cam ``(m, 4, 4)`` at physical times ``tau``."""
        G = self.gripper2base(tau)
        return geo.se3_inverse(self.X) @ geo.se3_inverse(G) @ self.Y


def _trajectory_poses(tau, traj) -> np.ndarray:
    R0, p0, rot_amp, rot_freq, rot_phase, pos_amp, pos_freq, pos_phase = traj
    # (m, 3, k) sinusoids summed over k: each component is a sum of k waves.
    phi = np.sum(rot_amp * np.sin(2 * np.pi * rot_freq * tau[:, None, None] + rot_phase), axis=-1)
    p = p0 + np.sum(pos_amp * np.sin(2 * np.pi * pos_freq * tau[:, None, None] + pos_phase), axis=-1)
    return geo.make_transform(R0 @ geo.so3_exp(phi), p)


def _random_rotation(rng) -> np.ndarray:
    q = rng.normal(size=4)
    return geo.matrix_from_quat(q / np.linalg.norm(q))


def _check(name, value, *, positive=False, fraction=False):
    v = float(value)
    if not np.isfinite(v) or v < 0 or (positive and v == 0) or (fraction and v >= 1):
        what = "a fraction in [0, 1)" if fraction else ("a positive number" if positive else "a non-negative number")
        raise InvalidInputError(f"{name}={value!r}; expected {what}")
    return v


def _stamps(rng, n, rate, phase, jitter):
    """Physical sample times ``k / rate + phase`` and their jittered stamps (same clock).

    The jitter is Gaussian, truncated at 0.4 periods so that stamps stay increasing.
    """
    tau = np.arange(n) / rate + phase
    e = np.clip(rng.normal(0.0, jitter, n), -0.4 / rate, 0.4 / rate) if jitter > 0 else np.zeros(n)
    return tau, tau + e


def _perturb(rng, T, rot_sigma, trans_sigma):
    if rot_sigma == 0 and trans_sigma == 0:
        return T
    out = T.copy()
    out[:, :3, :3] = T[:, :3, :3] @ geo.so3_exp(rng.normal(0.0, rot_sigma, (len(T), 3)))
    out[:, :3, 3] += rng.normal(0.0, trans_sigma, (len(T), 3))
    return out


def simulate_streams(duration=60.0, *, hand_rate=100.0, eye_rate=30.0, delta=0.0, jitter=0.5e-3,
                     drop_fraction=0.05, gap_duration=2.0, gap_in="eye", rotation_noise_deg=0.1,
                     translation_noise=0.5e-3, hand_rotation_noise_deg=None, hand_translation_noise=None,
                     eye_convention="target2cam", hand_time_origin=0.0, angular_amplitude=0.6,
                     position_amplitude=0.15, clock_drift=0.0, random_state=None):
    """Two asynchronous pose streams of one eye-in-hand session, with their truth.

    Parameters
    ----------
    duration : float
        Seconds of physical time both streams cover (the same session on two clocks).
    hand_rate, eye_rate : float
        Nominal sampling rates in Hz.
    delta : float
        The eye clock's offset (seconds, the README's sign): the eye sample of physical time
        ``tau`` is stamped ``hand_time_origin + tau - delta`` (without a clock drift).
    jitter : float
        Standard deviation (seconds) of the timestamp error of every sample, both streams
        (truncated at 0.4 periods).  The poses are those of the true sampling instants.
    drop_fraction : float
        Fraction of samples of each stream dropped at random.
    gap_duration : float
        Seconds without samples, placed at random in the middle half of the session
        (0: none).
    gap_in : {"eye", "hand", "both", "none"}
        Which stream the gap is in.
    rotation_noise_deg, translation_noise : float
        Per-axis standard deviations of the eye pose noise: ``R exp(omega)`` with
        ``omega ~ N(0, rotation_noise_deg)`` per axis, and ``t + v`` with
        ``v ~ N(0, translation_noise)`` (metres) per axis.
    hand_rotation_noise_deg, hand_translation_noise : float, optional
        The same for the hand stream; default equal to the eye's.
    eye_convention : {"target2cam", "cam2target"}
        What the eye stream stores (the ETH dataset stores cam2target).
    hand_time_origin : float
        Hand timestamp of physical time 0, e.g. an epoch time ``1.7e9`` to exercise
        absolute timestamps.
    angular_amplitude : float
        Peak amplitude (radians) of each rotation-vector component's excursion.
    position_amplitude : float
        Peak amplitude (metres) of each position component's excursion.
    clock_drift : float
        The rate of the eye clock against the hand clock, a fraction (1e-4 is 100 ppm, 0.36 s
        an hour; 0: none): the eye sample of physical time ``tau`` is stamped
        ``hand_time_origin - delta + tau / (1 + clock_drift)``, so the offset at eye time
        ``t`` is ``delta + clock_drift (t - (hand_time_origin - delta))``
        (:meth:`SimulationTruth.delta_at`).  Positive: the hand clock runs faster.  It
        draws no random numbers, so a seed gives the same session whatever the drift.
    random_state : None, int or numpy.random.Generator

    Returns
    -------
    hand : PoseStream
        gripper2base, stamped on the hand clock (name ``"hand"``).
    eye : PoseStream
        target2cam or cam2target, stamped on the eye clock (name ``"eye"``).
    truth : SimulationTruth

    Notes
    -----
    The trajectory: rotation ``R0 exp(phi(tau))`` and position ``p0 + q(tau)``, each
    component of ``phi`` and ``q`` a sum of 4 sinusoids with frequencies drawn from
    0.04-0.4 Hz, so the angular speed varies (the time offset is observable from the
    rotation angles alone) and the motion does not repeat within an hour (no
    ambiguous offsets).  Draws happen in a fixed order (geometry, then timestamps, then
    drops, then noise) so one seed gives one session.
    """
    rng = np.random.default_rng(random_state)
    duration = _check("duration", duration, positive=True)
    hand_rate = _check("hand_rate", hand_rate, positive=True)
    eye_rate = _check("eye_rate", eye_rate, positive=True)
    jitter = _check("jitter", jitter)
    drop_fraction = _check("drop_fraction", drop_fraction, fraction=True)
    gap_duration = _check("gap_duration", gap_duration)
    if not np.isfinite(float(delta)):
        raise InvalidInputError(f"delta={delta!r}; expected a finite number of seconds")
    clock_drift = float(clock_drift)
    if not (np.isfinite(clock_drift) and abs(clock_drift) < 0.1):
        raise InvalidInputError(f"clock_drift={clock_drift!r}; expected a rate fraction, |rate| < 0.1 "
                                "(1e-4 is 100 ppm)")
    check_eye_convention(eye_convention)
    if gap_in not in _GAP_IN:
        raise InvalidInputError(f"gap_in={gap_in!r}; expected one of {_GAP_IN}")
    if gap_duration > 0.25 * duration and gap_in != "none":
        raise InvalidInputError(f"gap_duration={gap_duration} s is more than a quarter of duration={duration} s")
    rot_sigma = np.radians(_check("rotation_noise_deg", rotation_noise_deg))
    trans_sigma = _check("translation_noise", translation_noise)
    hand_rot_sigma = rot_sigma if hand_rotation_noise_deg is None else \
        np.radians(_check("hand_rotation_noise_deg", hand_rotation_noise_deg))
    hand_trans_sigma = trans_sigma if hand_translation_noise is None else \
        _check("hand_translation_noise", hand_translation_noise)

    # --- geometry
    k = 4
    R0 = _random_rotation(rng)
    p0 = np.array([0.5, 0.0, 0.4]) + rng.normal(0.0, 0.05, 3)
    rot_amp = angular_amplitude / k * rng.uniform(0.6, 1.4, (3, k))
    rot_freq = rng.uniform(0.04, 0.4, (3, k))
    rot_phase = rng.uniform(0.0, 2 * np.pi, (3, k))
    pos_amp = position_amplitude / k * rng.uniform(0.6, 1.4, (3, k))
    pos_freq = rng.uniform(0.04, 0.4, (3, k))
    pos_phase = rng.uniform(0.0, 2 * np.pi, (3, k))
    traj = (R0, p0, rot_amp, rot_freq, rot_phase, pos_amp, pos_freq, pos_phase)
    X = geo.make_transform(_random_rotation(rng), rng.normal(0.0, 0.05, 3))
    # The target about half a metre beyond the gripper's mean position.
    Y = geo.make_transform(_random_rotation(rng), p0 + np.array([0.0, 0.0, -0.5]) + rng.normal(0.0, 0.05, 3))

    # --- timestamps: both streams cover physical times [0, duration]
    n_h = int(np.floor(duration * hand_rate)) + 1
    n_e = int(np.floor((duration - 1.0 / eye_rate) * eye_rate)) + 1
    tau_h, stamp_h = _stamps(rng, n_h, hand_rate, 0.0, jitter)
    tau_e, stamp_e = _stamps(rng, n_e, eye_rate, rng.uniform(0.0, 1.0 / eye_rate), jitter)
    gap = None
    if gap_duration > 0 and gap_in != "none":
        g0 = rng.uniform(0.25 * duration, 0.75 * duration - gap_duration)
        gap = (float(g0), float(g0 + gap_duration))

    def keep(tau, in_gap):
        mask = rng.uniform(size=len(tau)) >= drop_fraction
        mask[[0, -1]] = True  # keep the ends: the covered span is the session
        if gap is not None and in_gap:
            mask &= ~((tau > gap[0]) & (tau < gap[1]))
        return mask

    kh = keep(tau_h, gap_in in ("hand", "both"))
    ke = keep(tau_e, gap_in in ("eye", "both"))
    tau_h, stamp_h = tau_h[kh], stamp_h[kh]
    tau_e, stamp_e = tau_e[ke], stamp_e[ke]
    # The eye clock counts tau / (1 + rate) for tau of physical (hand) time; the jitter is
    # its own.  A subtraction of exactly 0 without a drift keeps the stamps bit for bit.
    stamp_e = stamp_e - tau_e * (clock_drift / (1.0 + clock_drift))

    # --- poses and noise
    G = _trajectory_poses(tau_h, traj)
    C = geo.se3_inverse(X) @ geo.se3_inverse(_trajectory_poses(tau_e, traj)) @ Y
    G = _perturb(rng, G, hand_rot_sigma, hand_trans_sigma)
    C = _perturb(rng, C, rot_sigma, trans_sigma)
    eye_T = C if eye_convention == "target2cam" else geo.se3_inverse(C)
    origin = float(hand_time_origin)
    hand = PoseStream(origin + stamp_h, G, name="hand")
    eye = PoseStream(origin + stamp_e - float(delta), eye_T, name="eye")
    truth = SimulationTruth(delta=float(delta), X=X, Y=Y, eye_convention=eye_convention, gap=gap,
                            hand_time_origin=origin, _trajectory=traj, clock_drift=clock_drift)
    return hand, eye, truth
