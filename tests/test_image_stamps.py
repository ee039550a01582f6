"""The clock offset between images and robot poses: :func:`estimate_image_time_offset`.

A free-running camera is simulated without rendering: a smooth camera path in front of the
board (sums of sinusoids in the tilts, the depth and the lateral offsets, so the board stays
in view), the robot pose that closes the hand-eye loop at every instant, the robot sampled at
100 Hz, and each frame's :class:`~axxb_cv.vision._detection.Detection` built from the board's
corners projected at the frame's true time, with pixel noise; the frame is stamped on a clock
that is ``DELTA`` behind the robot's.  Stills are simulated likewise, at the rests of a robot
that moves from station to station.
"""
from __future__ import annotations

import warnings

import numpy as np
import pytest

pytest.importorskip("cv2")

from axxb_cv import geometry as geo  # noqa: E402
from axxb_cv.errors import DegenerateMotionError, InvalidInputError  # noqa: E402
from axxb_cv.streams import PoseStream  # noqa: E402
from axxb_cv.synthetic.images import default_camera, project  # noqa: E402
from axxb_cv.vision import calibrate_hand_eye_from_images, parse_board  # noqa: E402
from axxb_cv.vision._detection import Detection  # noqa: E402

from axxb_cv.association._image_stamps import MIN_OFFSET_VIEWS, estimate_image_time_offset, match_images  # noqa: E402

BOARD = "chessboard:9x6:0.025"
SIZE = (640, 480)
#: The true offset: the frame stamped t was taken at robot time t + DELTA.
DELTA = 0.35
ROBOT_RATE = 100.0


class Session:
    """A simulated session: the robot stream, the frames' truth, the scene's X and Y."""

    def __init__(self, seed, setup="eye_in_hand"):
        rng = np.random.default_rng(seed)
        amp = rng.uniform(0.5, 1.0, (6, 3))
        # Weights summing to 1 keep every coordinate within [-1, 1].
        self._wave = (amp / amp.sum(axis=1, keepdims=True), rng.uniform(0.05, 0.4, (6, 3)),
                      rng.uniform(0.0, 2 * np.pi, (6, 3)))
        self.setup = setup
        self.X = geo.make_transform(geo.so3_exp(rng.normal(0.0, 0.5, 3)), rng.normal(0.0, 0.05, 3))
        self.Y = geo.make_transform(geo.so3_exp(rng.normal(0.0, 0.5, 3)), np.array([0.6, 0.0, 0.1]))
        self.K, self.dist = default_camera(SIZE)
        self.rng = rng

    def target2cam(self, s):
        """The camera path at path times ``s``: the board tilted by up to 25-30 deg, 0.37-0.53 m away."""
        amp, freq, phase = self._wave
        f = np.sum(amp[None] * np.sin(2 * np.pi * freq[None] * np.asarray(s, float)[:, None, None]
                                      + phase[None]), axis=-1)
        tilt = np.radians([25.0, 25.0, 30.0]) * f[:, :3]
        R = np.diag([1.0, -1.0, -1.0]) @ np.swapaxes(geo.so3_exp(tilt), 1, 2)  # face-on, then tilted
        centre = parse_board(BOARD).object_points().mean(axis=0)
        # The board's centre near the optical axis, not its first corner.
        t = np.column_stack([0.03 * f[:, 4:], 0.45 + 0.08 * f[:, 3]]) - R @ centre
        return geo.make_transform(R, t)

    def gripper2base(self, C):
        """The robot pose that closes the loop with the camera poses ``C``."""
        if self.setup == "eye_in_hand":   # G X C = Y, X cam2gripper, Y target2base
            return self.Y @ geo.se3_inverse(C) @ geo.se3_inverse(self.X)
        return self.X @ C @ geo.se3_inverse(self.Y)  # X cam2base, Y target2gripper: C = inv(X) G Y

    def detections(self, C, pixel_noise=0.1, prefix="frame"):
        """One Detection per camera pose: the projected corners with Gaussian noise (pixels)."""
        P = parse_board(BOARD).object_points()
        out = []
        for k, T in enumerate(C):
            uv = project(P, self.K, self.dist, T) + self.rng.normal(0.0, pixel_noise, (len(P), 2))
            assert uv.min() > 0 and np.all(uv.max(axis=0) < SIZE), "the board left the image"
            # A plain chessboard's corners, as detect_views gives them (numbering not fixed).
            out.append(Detection(k, f"{prefix}_{k:04d}.png", SIZE, np.arange(len(P)), uv, numbered=False))
        return out


def free_running(seed=0, *, duration=20.0, eye_rate=15.0, setup="eye_in_hand"):
    """``(session, robot stream, detections, stamps)`` of a camera filming a moving robot."""
    s = Session(seed, setup)
    t_robot = np.arange(0.0, duration + 1e-9, 1.0 / ROBOT_RATE)
    robot = PoseStream(t_robot, s.gripper2base(s.target2cam(t_robot)), name="robot")
    # The frames at their own phase, inside the robot's span; stamped DELTA behind.
    tau = np.arange(0.5, duration - 0.5, 1.0 / eye_rate) + 0.3 / eye_rate
    return s, robot, s.detections(s.target2cam(tau)), tau - DELTA


def stills(seed=1, *, n_stations=40, move=2.0, rest=1.0):
    """The same for stills: the robot moves ``move`` s to each station, rests ``rest`` s, one image mid-rest."""
    s = Session(seed)
    period = move + rest
    t_robot = np.arange(0.0, n_stations * period, 1.0 / ROBOT_RATE)
    k = np.floor(t_robot / period)
    u = np.clip((t_robot - k * period) / move, 0.0, 1.0)
    u = u * u * (3 - 2 * u)   # starts and stops smoothly, as a robot's move does
    # Stations 3.7 path-seconds apart: views that differ by tens of degrees.
    robot = PoseStream(t_robot, s.gripper2base(s.target2cam(3.7 * (k - 1 + u))), name="robot")
    station = np.arange(1, n_stations)
    tau = station * period + move + rest / 2
    return s, robot, s.detections(s.target2cam(3.7 * station), prefix="still"), tau - DELTA


# ----------------------------------------------------------------------------------
# a free-running camera
# ----------------------------------------------------------------------------------
# 10 Hz over 30 s: over 20 s the estimate warns that it rests on too few independent windows
# (about 15) to tell its own precision.
@pytest.mark.slow
@pytest.mark.parametrize("seed, eye_rate, duration, setup", [(0, 15.0, 20.0, "eye_in_hand"),
                                                             (1, 10.0, 30.0, "eye_in_hand"),
                                                             (2, 20.0, 20.0, "eye_to_hand")])
def test_offset_recovered_and_x_from_the_full_path(seed, eye_rate, duration, setup):
    s, robot, dets, stamps = free_running(seed, eye_rate=eye_rate, duration=duration, setup=setup)
    offset = estimate_image_time_offset(dets, stamps, robot, BOARD, s.K, s.dist, setup=setup)
    # Measured: errors of 0.03-0.3 ms against standard errors of 0.1-0.3 ms.
    assert abs(offset.delta - DELTA) < 2e-3, offset
    assert abs(offset.delta - DELTA) < 5 * offset.std_error + 2e-4, offset
    assert offset.std_error < 2e-3 and offset.reliable, offset.warnings

    paired, T, left_out = match_images(dets, stamps, robot, offset.delta)
    assert all(isinstance(d, Detection) for d in paired) and len(paired) + len(left_out) == len(dets)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the diagnostics are not what is tested here
        # The simulated robot is exact; estimating its noise over hundreds of views is slow.
        result = calibrate_hand_eye_from_images(paired, T, BOARD, camera_matrix=s.K, dist_coeffs=s.dist,
                                                setup=setup, robot_noise="exact")
    assert geo.rotation_distance_deg(result.R, s.X[:3, :3]) < 0.05
    assert np.linalg.norm(result.t - s.X[:3, 3]) < 2e-4  # metres: a fifth of a millimetre
    assert [d.source for d in result.detections] == [d.source for d in paired]  # no second detection


@pytest.mark.slow
def test_a_wrong_offset_spoils_x():
    # Why the offset matters: the same frames paired a tenth of a second off give a worse X.
    s, robot, dets, stamps = free_running(0)
    errors = []
    for delta in (DELTA, DELTA + 0.1):
        paired, T, _ = match_images(dets, stamps, robot, delta)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            r = calibrate_hand_eye_from_images(paired, T, BOARD, camera_matrix=s.K, dist_coeffs=s.dist,
                                               robot_noise="exact")
        errors.append(np.linalg.norm(r.t - s.X[:3, 3]))
    assert errors[1] > 10 * errors[0], errors


def test_unsorted_stamps_and_unusable_views():
    # Frames in another order than their stamps, and views without a board, change nothing.
    s, robot, dets, stamps = free_running(0)
    ref = estimate_image_time_offset(dets, stamps, robot, BOARD, s.K, s.dist)
    order = np.random.default_rng(3).permutation(len(dets))
    shuffled = [dets[k] for k in order]
    shuffled[5] = Detection(shuffled[5].index, shuffled[5].source, SIZE, reason="no board found")
    offset = estimate_image_time_offset(shuffled, stamps[order], robot, BOARD, s.K, s.dist)
    assert abs(offset.delta - ref.delta) < 0.5 * ref.std_error


def test_match_images_names_detections():
    s, robot, dets, stamps = free_running(0)
    late = stamps.copy()
    late[-1] = robot.end + 1.0
    _, _, left_out = match_images(dets, late, robot, DELTA)
    assert [v["source"] for v in left_out] == [dets[-1].source]


# ----------------------------------------------------------------------------------
# refusals: data without timing, bad input
# ----------------------------------------------------------------------------------
def test_stills_at_stations_are_refused():
    s, robot, dets, stamps = stills(n_stations=40)
    # The estimate alone would look fine (a perfect score, a small std_error): the rests
    # fit every offset that keeps the images inside them.
    with pytest.raises(DegenerateMotionError, match="at rest") as info:
        estimate_image_time_offset(dets, stamps, robot, BOARD, s.K, s.dist)
    assert "stills" in str(info.value) and "time_offset" in str(info.value)


def test_too_few_views_are_refused():
    s, robot, dets, stamps = stills(n_stations=15)
    assert len(dets) < MIN_OFFSET_VIEWS
    with pytest.raises(DegenerateMotionError, match="cannot be estimated from such data"):
        estimate_image_time_offset(dets, stamps, robot, BOARD, s.K, s.dist)


def test_poses_at_stations_only_are_refused():
    # One robot pose per still: interpolated between stations, the robot would seem to move
    # (and the estimate finds the offset at which the two samplings coincide, an artefact).
    s, robot, dets, stamps = stills(n_stations=60)
    at_stations = PoseStream(stamps + DELTA, robot.interpolate(stamps + DELTA)[0], name="robot")
    with pytest.raises(DegenerateMotionError, match="poses at stations"):
        estimate_image_time_offset(dets, stamps, at_stations, BOARD, s.K, s.dist)


def test_robot_at_rest_throughout_is_refused():
    s, robot, dets, stamps = free_running(0)
    still = PoseStream(robot.t, np.repeat(robot.T[:1], len(robot), axis=0), name="robot")
    with pytest.raises(DegenerateMotionError, match="cannot be estimated from such data"):
        estimate_image_time_offset(dets, stamps, still, BOARD, s.K, s.dist)


def test_bad_stamps():
    s, robot, dets, stamps = free_running(0)
    with pytest.raises(InvalidInputError, match="one time per view"):
        estimate_image_time_offset(dets, stamps[:-1], robot, BOARD, s.K, s.dist)
    twice = stamps.copy()
    twice[7] = twice[6]
    with pytest.raises(InvalidInputError, match="the same time"):
        estimate_image_time_offset(dets, twice, robot, BOARD, s.K, s.dist)
    bad = stamps.copy()
    bad[2] = np.nan
    with pytest.raises(InvalidInputError, match="frame_0002"):
        estimate_image_time_offset(dets, bad, robot, BOARD, s.K, s.dist)
    with pytest.raises(InvalidInputError, match="setup"):
        estimate_image_time_offset(dets, stamps, robot, BOARD, s.K, s.dist, setup="eye_on_hand")
