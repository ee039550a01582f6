"""Pairing asynchronous streams, calibrating on the pairs, and the batch cross-check.

Synthetic sessions (``axxb_cv.synthetic.simulate_streams``) have a known offset and X; the real ETH
recording (``tests/data/ethz_robot_arm_real_streams``, eye stream stored as
cam2target) is checked against EXPECTED.txt: the offset of best consistency near -0.02 s
and Park's X at dt = -0.02 s within 0.5 deg and 5 mm.
"""
from __future__ import annotations

import numpy as np
import pytest

from axxb_cv import calibrate_hand_eye, geometry as geo
from axxb_cv.errors import DegenerateMotionError, InvalidInputError
from axxb_cv.association import PoseStream, crosscheck, crosscheck_streams, estimate_time_offset, realign
from axxb_cv.association._crosscheck import batch_motion_sets
from axxb_cv.synthetic import simulate_streams

from axxb_testing import ETH_REFERENCE, assert_transform_close


@pytest.fixture(scope="module")
def session():
    return simulate_streams(60.0, delta=5.3, random_state=0)


@pytest.fixture(scope="module")
def realigned(session):
    hand, eye, _ = session
    return realign(hand, eye)


# ----------------------------------------------------------------------------------
# realign
# ----------------------------------------------------------------------------------
class TestRealign:
    def test_recovers_offset_and_X(self, session, realigned):
        _, _, truth = session
        r = realigned
        assert abs(r.delta - truth.delta) < 2e-3
        # 1,000 pairs at 0.1 deg / 0.5 mm noise on both streams: measured 0.02 deg, 0.2 mm.
        assert_transform_close(r.X, truth.X, rot_deg=0.1, trans=1e-3)
        assert r.result.method == "park" and r.time_offset is not None
        assert r.time_offset.delta == r.delta
        d = r.to_dict()  # the CLI's JSON keys (the README's convention)
        assert d["time_offset_s"] == r.delta and d["n_pairs"] == 1000 and d["method"] == "park"
        np.testing.assert_array_equal(np.array(d["X"]), r.X)

    def test_pairs_are_eye_samples_with_the_hand_at_t_plus_delta(self, session, realigned):
        hand, eye, truth = session
        r = realigned
        np.testing.assert_array_equal(r.timestamps, eye.t[r.eye_index])
        np.testing.assert_array_equal(r.T_target2cam, eye.T[r.eye_index])
        G, ok = hand.interpolate(r.timestamps + r.delta)
        assert ok.all()
        np.testing.assert_allclose(r.T_gripper2base, G, atol=1e-12)
        # Against the noise-free truth at the physical time of each eye sample: the hand
        # noise (0.1 deg, 0.5 mm per axis, halved at most by interpolation) and nothing more.
        tau = r.timestamps + truth.delta - truth.hand_time_origin
        rot = geo.rotation_distance_deg(r.T_gripper2base[:, :3, :3], truth.gripper2base(tau)[:, :3, :3])
        assert np.sqrt(np.mean(rot ** 2)) < 0.3

    def test_at_most_max_pairs_spread_over_the_recording(self, session, realigned):
        hand, eye, _ = session
        r = realigned
        assert r.n_pairs == 1000 and r.n_candidates > 1000
        assert r.n_candidates + r.n_dropped == len(eye)
        span = eye.t[-1] - eye.t[0]
        assert r.timestamps[-1] - r.timestamps[0] > 0.95 * span
        assert np.all(np.diff(r.eye_index) > 0)

    def test_subsample_and_no_cap(self, session, realigned):
        hand, eye, _ = session
        r = realign(hand, eye, delta=realigned.delta, subsample=7, max_pairs=None, method="park")
        assert r.time_offset is None
        assert r.n_pairs == int(np.ceil(r.n_candidates / 7))
        assert np.all(np.diff(r.eye_index) >= 7)

    def test_pairs_near_gaps_are_dropped(self):
        hand, eye, truth = simulate_streams(60.0, delta=-2.0, gap_in="both", gap_duration=3.0, random_state=1)
        margin = 0.05
        r = realign(hand, eye, gap_margin=margin, max_pairs=None, pairs="consecutive")
        t_hand = r.timestamps + r.delta
        for g0, g1 in hand.gaps:
            assert not np.any((t_hand > g0 - margin) & (t_hand < g1 + margin))
        for g0, g1 in eye.gaps:
            assert not np.any((r.timestamps > g0 - margin) & (r.timestamps < g1 + margin))
        assert len(hand.gaps) == 1 and len(eye.gaps) == 1
        # Park on consecutive motions 33 ms apart (about 1 deg each): measured 0.18 deg.
        assert_transform_close(r.X, truth.X, rot_deg=0.5)

    def test_cam2target_stream_with_its_convention_gives_the_same_X(self, session, realigned):
        hand, eye, _ = session
        r = realign(hand, eye.inverted(), eye_convention="cam2target", delta=realigned.delta)
        np.testing.assert_allclose(r.X, realigned.X, atol=1e-9)

    def test_eye_to_hand_setup_is_passed_on(self):
        # A fixed camera watching a target on the gripper: C = inv(X_c2b) G Y_t2g.
        hand, _, truth = simulate_streams(30.0, delta=0.0, jitter=0.0, drop_fraction=0.0, gap_duration=0.0,
                                          rotation_noise_deg=0.0, translation_noise=0.0, random_state=2)
        X = geo.make_transform(geo.so3_exp(np.array([0.1, 2.0, -0.3])), np.array([1.0, 0.2, 0.5]))
        Y = geo.make_transform(geo.so3_exp(np.array([0.3, 0.0, 0.2])), np.array([0.0, 0.05, 0.1]))
        eye = PoseStream(hand.t + 0.7, geo.se3_inverse(X) @ hand.T @ Y)  # eye clock 0.7 s late
        r = realign(hand, eye, setup="eye_to_hand")
        assert r.delta == pytest.approx(-0.7, abs=1e-4)
        assert_transform_close(r.X, X, rot_deg=1e-3)

    @pytest.mark.parametrize("kw, error, match", [
        (dict(eye_convention="cam2base"), InvalidInputError, "eye_convention"),
        (dict(subsample=0), InvalidInputError, "subsample"),
        (dict(subsample=2.5), InvalidInputError, "subsample"),
        (dict(max_pairs=2), InvalidInputError, "max_pairs"),
        (dict(gap_margin=-1.0), InvalidInputError, "gap_margin"),
        (dict(delta=np.inf), InvalidInputError, "delta"),
        (dict(delta=500.0), DegenerateMotionError, "have a hand pose"),
    ])
    def test_bad_arguments(self, session, kw, error, match):
        hand, eye, _ = session
        kw.setdefault("delta", 5.3)
        with pytest.raises(error, match=match):
            realign(hand, eye, **kw)

    def test_consistent_streams_have_no_warnings(self, realigned):
        assert realigned.warnings == [] and realigned.to_dict()["warnings"] == []

    def test_swapped_streams_are_reported(self, session, realigned):
        # The camera's poses as the hand and the robot's as the eye: a consistent problem
        # that only the rates (30 Hz "hand", 100 Hz "eye") give away.
        hand, eye, _ = session
        r = realign(eye, hand, delta=-realigned.delta)
        (w,) = r.warnings
        assert w.kind == "swapped_streams" and "probably swapped" in w
        assert f"{eye.rate:.4g} Hz" in w and f"{hand.rate:.4g} Hz" in w
        assert "as hand and the sensor's poses as eye" in w  # the library's words for the fix
        assert r.to_dict()["warnings"] == [w]

    def test_a_far_peak_is_confirmed_by_calibrating_at_both_candidates(self):
        # A short, noisy recording with little rotation (1 deg of noise per axis, 0.1 rad of
        # excursion, a 15 Hz eye, the rotation angle alone): the coarse peak at -16.06 s,
        # where the streams overlap by half, scores 0.394 by chance against 0.389 near the
        # true +0.374 s.  X on the far peak's pairs is 169 deg off and fits them with an RMS
        # residual of 5.2 deg; near the truth 3.2 deg, X 3.1 deg off (measured).  Seed 461
        # of a search over random sessions for a false peak (the simulator's defaults give
        # none in 600 sessions).
        hand, eye, truth = simulate_streams(35.555806547557154, delta=0.3737898729464737, eye_rate=15.0,
                                            gap_duration=1.2513508188558211, rotation_noise_deg=1.0,
                                            translation_noise=5e-3, angular_amplitude=0.1, random_state=461)
        alone = estimate_time_offset(hand, eye, channels=("angle",))
        assert abs(alone.delta - truth.delta) > 10.0 and abs(alone.second_delta - truth.delta) < 0.2
        r = realign(hand, eye, time_offset_options=dict(channels=("angle",)))
        # The rival, refined: 87 ms off at a std_error of 28 ms, with the warnings that say why.
        assert abs(r.delta - truth.delta) < 0.15
        assert geo.rotation_distance_deg(r.X[:3, :3], truth.X[:3, :3]) < 10.0
        (note,) = [w for w in r.time_offset.warnings if w.kind == "confirmed_offset"]
        assert "was not confirmed" in note and "-16.05" in note and "(delta)" in note
        assert r.time_offset.second_delta == pytest.approx(alone.delta)
        # Every warning of the time offset reaches the realignment, the result and the JSON.
        kinds = [w.kind for w in r.time_offset.warnings]
        assert {"rival_offset", "weak_correlation", "confirmed_offset"} <= set(kinds)
        for place in (r.warnings, r.result.diagnostics):
            assert [getattr(w, "kind", None) for w in place if getattr(w, "kind", None) in kinds] == kinds
            assert all(w.startswith("time offset: ") for w in place if getattr(w, "kind", None) in kinds)
        d = r.to_dict()
        assert [w for w in d["warnings"] if "was not confirmed" in w] == [f"time offset: {note}"]
        assert any("was not confirmed" in w for w in d["diagnostics"])
        assert d["time_offset"]["warnings"] == r.time_offset.warnings

    def test_a_time_unit_mismatch_is_noted_on_the_error(self, session):
        hand, eye, _ = session
        eye_ns = PoseStream(eye.t * 1e9, eye.T, name="eye_ns.csv")
        with pytest.raises(InvalidInputError) as info:
            realign(hand, eye_ns)
        notes = " ".join(getattr(info.value, "__notes__", []))
        assert "eye_ns.csv" in notes and "time_scale=1e-9" in notes


# ----------------------------------------------------------------------------------
# crosscheck
# ----------------------------------------------------------------------------------
class TestCrossCheck:
    def test_agrees_on_a_consistent_session(self, realigned):
        c = crosscheck(realigned)
        assert c.agree and c.verdict.startswith("AGREE") and c.likely_causes == []
        # Measured 0.07 deg / 0.2 mm; the batch method alone is within 0.1 deg of the truth
        # on these sessions (uniform-grid quadrature of each stream).
        assert c.rotation_deviation_deg < 0.5 and c.translation_deviation < 2e-3
        assert c.rotation_tolerance_deg == pytest.approx(2.0)  # the floor: residuals are small
        assert c.pairs_consistent and c.pair_angle_correlation > 0.99
        assert c.n_hand_motions > 3 * c.n_eye_motions > 0  # 100 Hz against 30 Hz grids: unpaired sets
        d = c.to_dict()
        assert d["agree"] is True and len(d["X_batch"]) == 4

    def test_batch_sets_alone_recover_X(self, session, realigned):
        hand, eye, truth = session
        from axxb_cv import solve_axxb
        A, B = batch_motion_sets(hand, eye, realigned.delta)
        assert len(A) != len(B)
        assert_transform_close(solve_axxb(A, B, method="batch"), truth.X, rot_deg=0.3, trans=2e-3)

    def test_wrong_eye_convention_is_detected(self, session, realigned):
        hand, eye, _ = session
        wrong = realign(hand, eye, eye_convention="cam2target", delta=realigned.delta)
        c = crosscheck(wrong)
        assert not c.agree and c.verdict.startswith("DISAGREE")
        assert c.likely_causes[0] == "eye_convention"
        assert "eye_convention='target2cam'" in c.verdict
        # The angles still match (they do not depend on the convention); X does not fit.
        assert c.pair_angle_correlation > 0.99 and c.pair_fit_rms_deg > 10 * c.pair_angle_rms_deg

    def test_wrong_offset_is_detected(self, session, realigned):
        hand, eye, _ = session
        c = crosscheck(realign(hand, eye, delta=realigned.delta + 0.5))
        assert not c.agree and c.likely_causes[0] == "time_offset"
        assert "wrong time offset" in c.verdict and c.pair_angle_correlation < 0.9

    def test_stream_form_matches_the_realignment_form(self, session, realigned):
        hand, eye, _ = session
        c = crosscheck_streams(hand, eye, realigned.X, delta=realigned.delta)
        assert c.agree
        assert c.X_batch == pytest.approx(crosscheck(realigned).X_batch, abs=1e-9)

    def test_bad_arguments(self, session, realigned):
        hand, eye, _ = session
        with pytest.raises(TypeError, match="X"):
            crosscheck_streams(hand, eye)
        with pytest.raises(InvalidInputError, match="takes a Realignment"):
            crosscheck(hand)
        with pytest.raises(TypeError):
            crosscheck(realigned, eye)
        with pytest.raises(InvalidInputError, match="window"):
            crosscheck(realigned, window=0.0)


# ----------------------------------------------------------------------------------
# an eye of unknown scale (monocular visual odometry)
# ----------------------------------------------------------------------------------
VO_SCALE = 0.37


def _scaled_stream(stream, factor):
    """``stream`` with its translations multiplied by ``factor`` (a number or one per pose)."""
    T = stream.T.copy()
    T[:, :3, 3] *= np.reshape(factor, (-1, 1))
    return PoseStream(stream.t, T, max_gap=stream.max_gap, name=stream.name)


@pytest.fixture(scope="module")
def vo_session(session):
    hand, eye, truth = session
    return hand, _scaled_stream(eye, VO_SCALE), truth


@pytest.fixture(scope="module")
def vo_realigned(vo_session):
    hand, eye, _ = vo_session
    return realign(hand, eye, method="andreff", estimate_scale=True)


class TestUnknownEyeScale:
    def test_recovers_offset_X_and_scale(self, vo_session, vo_realigned):
        _, _, truth = vo_session
        r = vo_realigned
        # As for the session in metres (TestRealign): the offset to 2 ms, X in the hand's unit
        # to 0.1 deg and 1 mm; 1,000 pairs give the scale to ~0.1 % (measured 0.06 %, with a
        # standard error of 0.04 %).
        assert abs(r.delta - truth.delta) < 2e-3
        assert_transform_close(r.X, truth.X, rot_deg=0.1, trans=1e-3)
        assert r.scale == pytest.approx(VO_SCALE, rel=5e-3)
        assert 0 < r.result.scale_std < 1e-3 * VO_SCALE
        assert abs(r.scale - VO_SCALE) < 5 * r.result.scale_std
        assert not any(d.startswith("unit mismatch") for d in r.result.diagnostics)
        d = r.to_dict()
        assert d["scale"] == r.scale and d["scale_std"] == r.result.scale_std
        assert d["time_offset"]["channels"] == ["angle"]

    def test_the_offset_uses_the_rotation_angle_alone(self, vo_realigned):
        to = vo_realigned.time_offset
        assert to.channels == ("angle",) and len(to.channel_scores) == 1 and to.score > 0.99

    def test_maximum_likelihood_estimates_it_too(self, vo_session, vo_realigned):
        hand, eye, truth = vo_session
        r = realign(hand, eye, method="maximum_likelihood", estimate_scale=True, delta=vo_realigned.delta)
        assert_transform_close(r.X, truth.X, rot_deg=0.1, trans=1e-3)
        assert r.scale == pytest.approx(VO_SCALE, rel=5e-3)

    def test_crosscheck_agrees_in_the_hand_unit(self, vo_session, vo_realigned):
        hand, eye, _ = vo_session
        c = crosscheck(vo_realigned)
        # The same bounds as for the session in metres (TestCrossCheck).
        assert c.agree and c.rotation_deviation_deg < 0.5 and c.translation_deviation < 2e-3
        s = crosscheck_streams(hand, eye, vo_realigned.X, delta=vo_realigned.delta, scale=vo_realigned.scale)
        assert s.agree and s.X_batch == pytest.approx(c.X_batch, abs=1e-9)
        with pytest.raises(InvalidInputError, match="scale"):
            crosscheck_streams(hand, eye, vo_realigned.X, delta=vo_realigned.delta, scale=-1.0)

    def test_without_the_option_the_diagnostic_names_the_scale(self, vo_session, vo_realigned):
        hand, eye, _ = vo_session
        r = realign(hand, eye, delta=vo_realigned.delta)
        (note,) = [d for d in r.result.diagnostics if d.startswith("unit mismatch")]
        assert "0.37 times" in note and "estimate_scale=True" in note

    def test_a_method_without_a_scale_is_refused(self, vo_session):
        hand, eye, _ = vo_session
        with pytest.raises(InvalidInputError, match="andreff, maximum_likelihood"):
            realign(hand, eye, method="park", estimate_scale=True, delta=5.3)

    def test_a_drifting_scale_leaves_the_angle_offset_alone(self, session):
        # Visual odometry's scale drifts: here from 0.3 to 0.45 over the minute.  The rotation
        # angle does not see it, so the angle-only offset is the one of the unscaled streams.
        hand, eye, truth = session
        drift = np.linspace(0.3, 0.45, len(eye))
        angle_only = estimate_time_offset(hand, _scaled_stream(eye, drift), channels=("angle",))
        reference = estimate_time_offset(hand, eye, channels=("angle",))
        assert angle_only.delta == pytest.approx(reference.delta, abs=1e-9)
        assert abs(angle_only.delta - truth.delta) < 2e-3
        with pytest.raises(InvalidInputError, match="channels"):
            estimate_time_offset(hand, eye, channels=("pitch",))


# ----------------------------------------------------------------------------------
# the real ETH recording
# ----------------------------------------------------------------------------------
# The reference X is axxb_testing.ETH_REFERENCE: EXPECTED.txt, OpenCV PARK at dt = -0.02 s.


@pytest.fixture(scope="module")
def eth_realigned(eth_streams):     # eth_streams: conftest.py
    hand, eye = eth_streams
    return realign(hand, eye, eye_convention="cam2target")


def _consistency_minimum(hand, eye):
    """Offset of the smallest RMS rotation residual of Park's X: EXPECTED.txt's criterion.

    Every 15th camera sample (fixed for every dt), on a 5 ms grid, with a parabola through
    the three best points.
    """
    idx = np.flatnonzero(hand.valid_at(eye.t, margin=0.1))[::15]
    C = geo.se3_inverse(eye.T[idx])
    grid = np.arange(-0.06, 0.0251, 0.005)
    rms = []
    for dt in grid:
        G, _ = hand.interpolate(eye.t[idx] + dt)
        rms.append(calibrate_hand_eye(G, C, method="park").rms_rotation_deg)
    k = int(np.argmin(rms))
    y0, y1, y2 = rms[k - 1:k + 2]
    return grid[k] + 0.5 * (y0 - y2) / (y0 - 2 * y1 + y2) * 0.005


class TestETH:
    def test_offset_within_10ms_of_best_consistency(self, eth_streams, eth_realigned):
        hand, eye = eth_streams
        r = eth_realigned
        assert abs(r.delta - (-0.02)) <= 0.010
        # On a 5 ms grid the consistency minimum is at -0.016 s; the invariants give
        # -0.0168 s: one millisecond apart, within the estimate's std_error (1.9 ms).
        best = _consistency_minimum(hand, eye)
        assert abs(best - (-0.016)) < 3e-3
        assert abs(r.delta - best) < 3e-3

    def test_X_close_to_the_reference(self, eth_realigned):
        # Measured 0.12 deg and 2.7 mm (1,000 pairs, Park, delta = -0.0168 s).
        assert_transform_close(eth_realigned.X, ETH_REFERENCE, rot_deg=0.5, trans=5e-3)

    def test_crosscheck_agrees(self, eth_realigned):
        c = crosscheck(eth_realigned)
        # Measured 0.97 deg / 4.8 mm apart, tolerances 2.4 deg / 43 mm.
        assert c.agree, c.verdict
        assert c.rotation_deviation_deg < 2.0 and c.translation_deviation < 0.01

    def test_wrong_eye_convention_disagrees(self, eth_streams, eth_realigned):
        hand, eye = eth_streams
        wrong = realign(hand, eye, eye_convention="target2cam", delta=eth_realigned.delta)
        c = crosscheck(wrong)
        assert not c.agree and c.likely_causes[0] == "eye_convention"
        assert "DISAGREE" in c.verdict and "cam2target" in c.verdict
