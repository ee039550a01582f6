"""From images to X: accuracy against the Cramer-Rao bound and the pose-based default, and speed.

Four tables, on scenes of :func:`axxb_cv.synthetic.images.image_scene` (seeded; the code was
tuned on other seeds, listed in ``benchmarks/README.md``):

1. ``renders``: noise-free rendered images (area-sampled, no blur, no pixel noise) through
   :func:`axxb_cv.calibrate_hand_eye_from_images`: X's error is the renderer's own precision
   (its corners are exact to the sub-sampling of the pixel area).
2. ``crb``: white corner noise on the true corners: the RMS error of the refinement against
   the Cramer-Rao bound of the reprojection model (:func:`fisher_covariance`, corners and
   robot poses), and against the pose-based default (maximum likelihood on per-view PnP poses
   of the same corners), eye-in-hand and eye-to-hand.
3. ``bent``: a board that sags by a few mm: with the shape model, without it, and the flat
   board's accuracy on the same views.
4. ``speed``: 100 rendered views of a 14x9 board at 1920x1080: detection and refinement times.

    python benchmarks/bench_images.py [--tables renders crb bent speed] [--trials 50]
"""
from __future__ import annotations

import argparse
import time
import warnings

import numpy as np

from axxb_cv import HandEyeWarning, calibrate_hand_eye, calibrate_hand_eye_from_images
from axxb_cv import geometry as geo
from axxb_cv.synthetic.images import image_scene
from axxb_cv.vision._camera import distortion8
from axxb_cv.vision._detection import Detection
from axxb_cv.vision._pnp import solve_view_poses
from axxb_cv.vision.refinement import fisher_covariance, refine_reprojection

#: Seeds of the reported trials (the code was tuned on seeds 0-99 of other scenes).
REPORT_SEEDS = 1000


def _error(X_true, X):
    e = geo.se3_log(geo.se3_inverse(X_true) @ X)
    return e


def _rms(errors):
    e = np.asarray(errors)
    return (float(np.degrees(np.sqrt(np.mean(np.sum(e[:, :3] ** 2, 1))))),
            float(np.sqrt(np.mean(np.sum(e[:, 3:] ** 2, 1)))))


def table_renders(args):
    print("\n## Noise-free renders (area-sampled 8x8 per pixel, no blur, no noise): X error")
    print("| board | setup | views | size | rotation (deg) | translation (mm) | reprojection RMS (px) | "
          "bound at that corner error: rot (deg) / trans (mm) |")
    print("|---|---|---:|---|---:|---:|---:|---|")
    for spec, setup in (("chessboard:9x6:20:markers", "eye_in_hand"), ("chessboard:9x6:20:markers", "eye_to_hand"),
                        ("charuco:7x5:30:22:DICT_5X5_100", "eye_in_hand"), ("circles:4x11:15", "eye_in_hand")):
        sc = image_scene(spec, 15, setup=setup, image_size=(1280, 720), blur_px=0.0, noise_std=0.0,
                         supersample=8, random_state=REPORT_SEEDS + 1 + (setup == "eye_to_hand"))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", HandEyeWarning)
            r = calibrate_hand_eye_from_images(sc.images, sc.T_gripper2base, spec, camera_matrix=sc.camera_matrix,
                                               dist_coeffs=sc.dist_coeffs, setup=setup, robot_noise="exact")
        e = _error(sc.X, r.X)
        # What corners as far off as these allow: the Cramer-Rao bound at the estimated
        # corner noise (the detector's error on exact renders, not white, so only a scale).
        crb = fisher_covariance(sc.T_gripper2base_true, sc.X, sc.Y, sc.board, sc.camera_matrix,
                                distortion8(sc.dist_coeffs), setup=setup, pixel_noise=r.pixel_noise,
                                mask=_mask(r, sc.board))
        print(f"| {spec} | {setup} | {len(r.views_used)}/15 | 1280x720 | {np.degrees(np.linalg.norm(e[:3])):.2e} | "
              f"{np.linalg.norm(e[3:]):.2e} | {r.reprojection_rms_px:.3f} | "
              f"{np.degrees(np.sqrt(np.trace(crb[:3, :3]))):.2e} / {np.sqrt(np.trace(crb[3:, 3:])):.2e} |")


def _mask(result, board):
    mask = np.zeros((15, board.n_points), bool)
    for d in result.detections:
        if d.ok:
            mask[d.index, d.ids] = True
    return mask


def _pose_based(sc, pixels):
    n, N = pixels.shape[:2]
    dets = [Detection(index=i, source=f"view {i}", image_size=sc.image_size, ids=np.arange(N),
                      corners=pixels[i]) for i in range(n)]
    poses = solve_view_poses(dets, sc.board, sc.camera_matrix, sc.dist_coeffs,
                             T_gripper2base=sc.T_gripper2base, setup=sc.setup)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", HandEyeWarning)
        return calibrate_hand_eye(sc.T_gripper2base[poses.views], poses.T_target2cam, setup=sc.setup)


def table_crb(args):
    print(f"\n## White corner noise: RMS error over {args.trials} trials vs the Cramer-Rao bound "
          "(ratio ± its bootstrap standard error)")
    print("| setup | views | corner noise (px) | robot noise (deg / mm) | refined rot (deg) | CRB rot | "
          "ratio | refined trans (mm) | CRB trans | ratio | pose-based rot / trans | refined better by |")
    print("|---|---:|---:|---|---:|---:|---|---:|---:|---|---|---|")
    for setup in ("eye_in_hand", "eye_to_hand"):
        for n_views, px, robot in ((20, 0.3, (0.0, 0.0)), (20, 0.3, (0.01, 0.05)), (50, 0.5, (0.01, 0.05))):
            sc = image_scene("chessboard:14x9:20:markers", n_views, setup=setup, image_size=(1920, 1080),
                             render=False, random_state=REPORT_SEEDS + 7 + (setup == "eye_to_hand"))
            n, N = sc.corners.shape[:2]
            d8 = distortion8(sc.dist_coeffs)
            crb = fisher_covariance(sc.T_gripper2base_true, sc.X, sc.Y, sc.board, sc.camera_matrix, d8,
                                    setup=setup, pixel_noise=px, robot_noise=robot)
            ours, base = [], []
            for t in range(args.trials):
                rng = np.random.default_rng(REPORT_SEEDS + 100 + t)
                pixels = sc.corners + rng.normal(size=sc.corners.shape) * px
                G = sc.T_gripper2base_true @ geo.se3_exp(np.c_[rng.normal(size=(n, 3)) * np.radians(robot[0]),
                                                                rng.normal(size=(n, 3)) * robot[1]])
                sc.T_gripper2base = G
                start = _pose_based(sc, pixels)
                r = refine_reprojection(G, pixels, np.ones((n, N), bool), sc.board, sc.camera_matrix, d8,
                                        start.X, start.Y, setup=setup)
                ours.append(_error(sc.X, r.X))
                base.append(_error(sc.X, start.X))
            (ro, to), (rb, tb) = _rms(ours), _rms(base)
            cr, ct = np.degrees(np.sqrt(np.trace(crb[:3, :3]))), np.sqrt(np.trace(crb[3:, 3:]))
            sr, st = _bootstrap_spread(ours)
            print(f"| {setup} | {n_views} | {px} | {robot[0]} / {robot[1]} | {ro:.4f} | {cr:.4f} | "
                  f"{ro / cr:.3f} ± {sr * ro / cr:.3f} | {to:.4f} | {ct:.4f} | {to / ct:.3f} ± {st * to / ct:.3f} | "
                  f"{rb:.4f} / {tb:.4f} | {rb / ro:.2f}x / {tb / to:.2f}x |")


def _bootstrap_spread(errors, draws=2000):
    """Relative standard error of the two RMS values (rotation, translation), by resampling
    the trials: the errors of X concentrate in its weakest directions, so an RMS over a few
    dozen trials varies more than three independent axes would suggest."""
    e = np.asarray(errors)
    rng = np.random.default_rng(0)
    rot, trans = np.sum(e[:, :3] ** 2, 1), np.sum(e[:, 3:] ** 2, 1)
    idx = rng.integers(0, len(e), (draws, len(e)))
    r = np.sqrt(rot[idx].mean(1))
    t = np.sqrt(trans[idx].mean(1))
    return float(r.std() / r.mean()), float(t.std() / t.mean())


def table_bent(args):
    print(f"\n## A bent board (corner noise 0.3 px, {args.trials} trials, 20 views, board_shape on / off)")
    print("| setup | sag (mm) | model | rot (deg) | trans (mm) | reprojection RMS (px) | vs flat board |")
    print("|---|---|---|---:|---:|---:|---|")
    for setup in ("eye_in_hand", "eye_to_hand"):
        sag = np.array([3.0, 2.0, 0.5])
        results = {}
        for label, shape, model in (("flat board", None, False), ("bent, shape model", sag, True),
                                    ("bent, flat model", sag, False)):
            sc = image_scene("chessboard:14x9:20:markers", 20, setup=setup, image_size=(1920, 1080),
                             render=False, shape=shape,
                             random_state=REPORT_SEEDS + 9 + (setup == "eye_to_hand"))
            n, N = sc.corners.shape[:2]
            d8 = distortion8(sc.dist_coeffs)
            errs, rms = [], []
            for t in range(args.trials):
                rng = np.random.default_rng(REPORT_SEEDS + 300 + t)
                pixels = sc.corners + rng.normal(size=sc.corners.shape) * 0.3
                r = refine_reprojection(sc.T_gripper2base, pixels, np.ones((n, N), bool), sc.board,
                                        sc.camera_matrix, d8, sc.X, sc.Y, setup=setup, board_shape=model)
                errs.append(_error(sc.X, r.X))
                rms.append(r.rms_px)
            results[label] = _rms(errs)
            ref = results["flat board"]
            rot, trans = results[label]
            print(f"| {setup} | {'-' if shape is None else '/'.join(f'{v:g}' for v in sag)} | {label} | {rot:.4f} | "
                  f"{trans:.4f} | {np.mean(rms):.3f} | {rot / ref[0]:.2f}x / {trans / ref[1]:.2f}x |")


def table_speed(args):
    print("\n## 100 views of a 14x9 marker board at 1920x1080 (rendered with blur 0.7 px, noise 2)")
    t0 = time.perf_counter()
    sc = image_scene("chessboard:14x9:20:markers", 100, image_size=(1920, 1080), robot_noise=(0.01, 0.05),
                     random_state=REPORT_SEEDS + 11)
    t_render = time.perf_counter() - t0
    from axxb_cv.vision import refinement
    spent = {}
    original = refinement.refine_reprojection

    def timed(*a, **k):
        t = time.perf_counter()
        out = original(*a, **k)
        spent["refine"] = spent.get("refine", 0.0) + time.perf_counter() - t
        return out

    import axxb_cv.vision._calibrate as calibrate_module
    calibrate_module.refine_reprojection = timed
    try:
        t0 = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", HandEyeWarning)
            r = calibrate_hand_eye_from_images(sc.images, sc.T_gripper2base, "chessboard:14x9:20:markers",
                                               camera_matrix=sc.camera_matrix, dist_coeffs=sc.dist_coeffs,
                                               workers=args.workers)
        total = time.perf_counter() - t0
    finally:
        calibrate_module.refine_reprojection = original
    e = _error(sc.X, r.X)
    print("| rendering (not counted) | detection + PnP + start + refinement | of which refinement (flat + shape test) | views used | error rot (deg) / trans (mm) |")
    print("|---:|---:|---:|---:|---|")
    print(f"| {t_render:.1f} s | {total:.1f} s | {spent.get('refine', 0.0):.2f} s | {len(r.views_used)}/100 | "
          f"{np.degrees(np.linalg.norm(e[:3])):.4f} / {np.linalg.norm(e[3:]):.4f} |")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--tables", nargs="+", default=["renders", "crb", "bent", "speed"],
                        choices=["renders", "crb", "bent", "speed"])
    parser.add_argument("--trials", type=int, default=50)
    parser.add_argument("--workers", type=int, default=None)
    args = parser.parse_args(argv)
    for name in args.tables:
        globals()[f"table_{name}"](args)


if __name__ == "__main__":
    main()
