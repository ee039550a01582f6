"""Clocks that drift: the simulator's ``clock_drift``, the drift model, pairing with it, and the check.

The drift model (``estimate_time_offset(model="offset+drift")``, ``realign(clock_model=...)``)
was developed on the simulated sessions of seeds 1, 2, 3 and 2024; the sessions here are
drawn from seeds 7 and 8, held out.

The main session is 15 minutes at 300 ppm with the simulator's default impairments (0.5 ms
jitter, 5 % drops, a 2 s eye gap, 0.1 deg / 0.5 mm noise on both streams): the offset
changes by 270 ms over the recording, so one offset is off by more than 100 ms at the
ends, while the line is within a fraction of a millisecond everywhere.  The hour at
100 ppm is ``benchmarks/bench_realign.py --drift``'s.
"""
from __future__ import annotations

import numpy as np
import pytest

from axxb_cv.errors import InvalidInputError
from axxb_cv.association import crosscheck, estimate_time_offset, realign
from axxb_cv.association._clock import ClockModel, check_drift, fit_clock_drift, warp_eye_times
from axxb_cv.association.options import cli_text
from axxb_cv.synthetic import simulate_streams

from axxb_testing import assert_transform_close

RATE = 3e-4          # 300 ppm: 270 ms over 15 minutes
DURATION = 900.0
TARGET = 2e-3        # seconds: the required bound on |delta_est(t) - delta_true(t)|


@pytest.fixture(scope="module")
def drifting():
    return simulate_streams(DURATION, delta=2.5, clock_drift=RATE, hand_time_origin=1.7e9, random_state=7)


@pytest.fixture(scope="module")
def single(drifting):
    hand, eye, _ = drifting
    return estimate_time_offset(hand, eye)


@pytest.fixture(scope="module")
def with_drift(drifting, single):
    hand, eye, _ = drifting
    # The same as estimate_time_offset(hand, eye, model="offset+drift"), without repeating
    # the single-offset estimate it starts from.
    return fit_clock_drift(hand, eye, single)


def _time_error(drifting, delta_at):
    """max over the eye samples of |delta_est(t) - delta_true(t)|, seconds."""
    _, eye, truth = drifting
    return float(np.max(np.abs(delta_at(eye.t) - truth.delta_at(eye.t))))


# ----------------------------------------------------------------------------------
# the simulator
# ----------------------------------------------------------------------------------
class TestSimulator:
    def test_the_drift_moves_only_the_eye_stamps(self):
        kw = dict(delta=1.5, hand_time_origin=1.7e9, random_state=3)
        hand0, eye0, truth0 = simulate_streams(60.0, **kw)
        hand, eye, truth = simulate_streams(60.0, clock_drift=1e-4, **kw)
        np.testing.assert_array_equal(hand.t, hand0.t)
        np.testing.assert_array_equal(hand.T, hand0.T)
        np.testing.assert_array_equal(eye.T, eye0.T)
        assert truth0.clock_drift == 0.0 and truth.clock_drift == 1e-4
        # Physical time tau is stamped origin - delta + tau / (1 + rate) (plus jitter).
        tau = (eye0.t - truth0.eye_time_origin)
        np.testing.assert_allclose(eye.t - truth.eye_time_origin, tau - tau * 1e-4 / (1 + 1e-4), atol=1e-6)

    def test_delta_at_gives_the_hand_time_of_each_eye_sample(self):
        # Without noise or jitter, the hand pose at t + delta_at(t) is the eye sample's own.
        hand, eye, truth = simulate_streams(120.0, delta=-3.0, clock_drift=-2e-4, jitter=0.0,
                                            rotation_noise_deg=0.0, translation_noise=0.0, random_state=4)
        tau = eye.t + truth.delta_at(eye.t) - truth.hand_time_origin
        C = truth.target2cam(tau)
        np.testing.assert_allclose(C, eye.T, atol=1e-9)
        assert truth.delta_at(truth.eye_time_origin) == pytest.approx(-3.0)
        assert truth.delta_at(eye.t[-1]) - truth.delta_at(eye.t[0]) == pytest.approx(-2e-4 * eye.duration, rel=1e-3)

    def test_an_impossible_rate_is_refused(self):
        with pytest.raises(InvalidInputError, match="clock_drift"):
            simulate_streams(10.0, clock_drift=0.5)


# ----------------------------------------------------------------------------------
# the drift model
# ----------------------------------------------------------------------------------
class TestDriftModel:
    def test_one_offset_is_tens_of_milliseconds_off_at_the_ends(self, drifting, single):
        # Measured 136 ms: the offset changes by 270 ms, one offset sits near its middle.
        assert _time_error(drifting, single.delta_at) > 0.1
        assert single.model == "offset" and single.clock is None and single.rate == 0.0

    @pytest.mark.slow
    def test_the_line_is_within_2ms_everywhere(self, drifting, single, with_drift):
        _, eye, truth = drifting
        c = with_drift.clock
        assert isinstance(c, ClockModel) and with_drift.model == "offset+drift"
        # Measured 0.2 ms; the bound is the required.
        assert _time_error(drifting, with_drift.delta_at) <= TARGET
        # The rate to a few ppm and within 5 of its standard errors (measured 0.32 ppm off
        # at a standard error of 0.30 ppm); delta_0 likewise at t_0, the middle of the eye
        # stream (measured 0.06 ms off, standard error 0.065 ms).
        assert c.t_0 == pytest.approx(0.5 * (eye.start + eye.end))
        assert abs(c.rate - RATE) < 2e-6 and abs(c.rate - RATE) < 5 * c.rate_std
        err0 = with_drift.delta - truth.delta_at(c.t_0)
        assert abs(err0) < 5 * c.delta_0_std and 0 < c.delta_0_std < 1e-3
        assert with_drift.delta == c.delta_0 and with_drift.rate == c.rate
        np.testing.assert_allclose(with_drift.delta_at(eye.t), c.delta_at(eye.t))
        # 900 s in segments of about 300 s: three, all used, scattering as their errors say.
        assert len(c.segment_used) == 3 and c.segment_used.all()
        assert c.birge_ratio < 3 and not with_drift.warnings
        assert with_drift.score > single.score  # the drift-corrected stamps fit better

    @pytest.mark.slow
    def test_the_entry_point_gives_the_same_fit(self, drifting, with_drift):
        hand, eye, _ = drifting
        direct = estimate_time_offset(hand, eye, model="offset+drift")
        assert direct.delta == pytest.approx(with_drift.delta, abs=1e-9)
        assert direct.rate == pytest.approx(with_drift.rate, abs=1e-12)

    def test_warping_removes_the_drift(self, drifting, with_drift):
        _, eye, _ = drifting
        c = with_drift.clock
        warped = warp_eye_times(eye, c.rate, c.t_0)
        np.testing.assert_allclose(warped.t + c.delta_0, eye.t + c.delta_at(eye.t), rtol=0, atol=1e-6)

    def test_a_recording_without_drift_gets_a_rate_near_zero(self):
        hand, eye, _ = simulate_streams(90.0, delta=0.7, random_state=8)
        est = estimate_time_offset(hand, eye, model="offset+drift")
        # 3 segments of 30 s: a standard error of a few ppm (measured 3 ppm).
        assert abs(est.rate) < 5 * est.clock.rate_std + 1e-6
        assert abs(est.delta - 0.7) < 2e-3

    def test_too_short_for_segments(self):
        hand, eye, _ = simulate_streams(20.0, random_state=8)
        with pytest.raises(InvalidInputError, match="too short for a drift model") as info:
            estimate_time_offset(hand, eye, model="offset+drift")
        assert "no --clock-drift" in cli_text(info.value)
        with pytest.raises(InvalidInputError, match="clock model"):
            estimate_time_offset(hand, eye, model="drift")


# ----------------------------------------------------------------------------------
# pairing with it, and the check of drift a model ignores
# ----------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def realigned_single(drifting):
    hand, eye, _ = drifting
    return realign(hand, eye)


@pytest.fixture(scope="module")
def realigned_drift(drifting):
    hand, eye, _ = drifting
    return realign(hand, eye, clock_model="offset+drift")


class TestRealign:
    @pytest.mark.slow
    def test_pairs_use_the_line(self, drifting, realigned_drift):
        hand, eye, truth = drifting
        r = realigned_drift
        assert r.clock_model == "offset+drift" and r.clock is r.time_offset.clock
        np.testing.assert_allclose(r.hand_timestamps, r.timestamps + r.clock.delta_at(r.timestamps))
        G, ok = hand.interpolate(r.hand_timestamps)
        assert ok.all()
        np.testing.assert_allclose(r.T_gripper2base, G, atol=1e-12)
        # As for a session without drift (test_realign): 0.1 deg and 1 mm.
        assert_transform_close(r.X, truth.X, rot_deg=0.1, trans=1e-3)

    def test_single_offset_pairs_fit_worse(self, realigned_single, realigned_drift):
        # Pairs up to 136 ms apart in time do not fit one X: measured 3.8 deg RMS against
        # 0.31 deg on the line's pairs.  (X itself is biased little here, 0.034 deg against
        # 0.029 deg: the errors of the two halves of the recording have opposite signs.)
        assert realigned_single.result.rms_rotation_deg > 5 * realigned_drift.result.rms_rotation_deg
        assert any("the clocks drift" in w for w in crosscheck(realigned_single).warnings)

    def test_json_block(self, realigned_single, realigned_drift):
        d = realigned_drift.to_dict()["clock_model"]
        c = realigned_drift.clock
        assert d["model"] == "offset+drift" and d["rate_ppm"] == pytest.approx(c.rate * 1e6)
        assert d["delta_0_s"] == realigned_drift.delta and d["t_0_s"] == c.t_0
        assert d["rate_std_ppm"] > 0 and d["delta_0_std_s"] > 0 and len(d["segments"]) == 3
        s = realigned_single.to_dict()["clock_model"]
        assert s["model"] == "offset" and s["rate_ppm"] == 0.0 and s["t_0_s"] is None

    def test_crosscheck_says_the_clocks_drift(self, realigned_single):
        c = crosscheck(realigned_single)
        assert c.drift is not None and c.drift.significant
        # The first and last 5 minutes, 594 s apart: 178 ms at 60 sigma (measured).
        assert c.drift.rate_ppm == pytest.approx(RATE * 1e6, rel=0.02)
        (w,) = c.warnings
        assert w.kind == "clock_drift" and "the clocks drift by about +300 ppm" in w
        # The single offset's error at the ends, extrapolated from the two segments: measured
        # 136 ms against the truth.
        assert "off by up to about 13" in w
        assert "clock_model='offset+drift'" in w and "use --clock-drift" in cli_text(w)
        assert c.to_dict()["drift"]["significant"] is True

    def test_crosscheck_of_the_line_is_quiet(self, realigned_drift):
        c = crosscheck(realigned_drift)
        assert c.agree and c.drift is not None and not c.drift.significant and c.warnings == []
        assert abs(c.drift.excess) < 1e-3

    def test_delta_and_the_drift_model_exclude_each_other(self, drifting):
        hand, eye, _ = drifting
        with pytest.raises(InvalidInputError, match="drift model estimates"):
            realign(hand, eye, delta=2.5, clock_model="offset+drift")
        with pytest.raises(InvalidInputError, match="clock model"):
            realign(hand, eye, clock_model="linear")


def test_check_drift_on_a_session_without_drift():
    hand, eye, truth = simulate_streams(60.0, delta=5.3, random_state=8)
    c = check_drift(hand, eye, lambda t: np.full(np.shape(t), truth.delta))
    # 20 s segments 38 s apart: measured 2.5 ms apart at 2.2 sigma, below the 5 sigma of a
    # warning (and barely above its 2 ms floor: one minute holds little information on a rate).
    assert c is not None and not c.significant and c.warning is None
    assert check_drift(*simulate_streams(20.0, random_state=8)[:2], lambda t: np.zeros(np.shape(t))) is None
