"""Accuracy under the noise real rigs have: the default method against cv2's five and ours.

For each noise model of :mod:`axxb_cv.synthetic.rigs` (and their random mixture) the script
simulates ``--scenes`` seeded recordings of ``--poses`` stations, calibrates each with the
default ``calibrate_hand_eye`` (maximum likelihood), with our other methods and with
``cv2.calibrateHandEye``'s five, and prints per method the median and 90th-percentile rotation
(deg) and translation (mm) errors against the simulated truth, with the ratio of the best cv2
method's error to the default's (above 1: the default is better).  ``--views`` adds, for one
model, how the median error falls as stations are added (10 to 80); ``--coverage`` the
calibration of ``result.covariance`` (predicted over empirical standard deviation of each
component of X's error, per model), and with ``--modes`` the same for scenes with a wrong
kinematic model calibrated with their ``robot_error_modes``.

Seeds: scene ``k`` of a model uses ``random_state = seed0 + k``; the code was tuned on
``--seed0 0`` (seeds 0-99) and the tables of benchmarks/README.md are from the held-out seeds
``--seed0 100000``.

Run: ``python benchmarks/bench_realistic_noise.py [--scenes 100] [--seed0 100000]``; it needs
OpenCV (``pip install "axxb-cv[opencv]"``).
"""
from __future__ import annotations

import argparse
import time
import warnings

import numpy as np

import axxb_cv
from axxb_cv import geometry as geo
from axxb_cv.synthetic import dh_error_modes, random_rig_scene, rig_scene

#: name -> keyword arguments of rig_scene (None: random_rig_scene, the mixture).
MODELS = {
    "twist + anisotropic": dict(robot_noise="twist", camera_noise="anisotropic"),
    "twist + pnp": dict(robot_noise="twist", camera_noise="pnp"),
    "joints + pnp": dict(robot_noise="joints", camera_noise="pnp"),
    "kinematic + pnp": dict(robot_noise="kinematic", camera_noise="pnp"),
    "twist + anisotropic, t(3)": dict(robot_noise="twist", camera_noise="anisotropic", tails=3.0),
    "mixture": None,
}
OURS = ["park", "tsai", "horaud", "andreff", "daniilidis", "nonlinear"]
CV2 = {"cv2 tsai": 0, "cv2 park": 1, "cv2 horaud": 2, "cv2 andreff": 3, "cv2 daniilidis": 4}


def scene_of(model, n, setup, seed):
    if MODELS[model] is None:
        return random_rig_scene(n, setup=setup, random_state=seed)
    return rig_scene(n, setup=setup, random_state=seed, **MODELS[model])


def errors(X, X_true):
    """Rotation (deg) and translation (mm, scenes in metres) error of X."""
    D = geo.se3_inverse(X_true) @ X
    return (float(np.degrees(geo.rotation_angle(D[None, :3, :3])[0])),
            1e3 * float(np.linalg.norm(X[:3, 3] - X_true[:3, 3])))


def calibrate_all(scene, setup):
    import cv2

    out = {}
    G, C = scene.T_gripper2base, scene.T_target2cam
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for name in ["default"] + OURS:
            try:
                kwargs = {} if name == "default" else {"method": name}
                out[name] = errors(axxb_cv.calibrate_hand_eye(G, C, setup=setup, **kwargs).X,
                                   scene.X_true)
            except axxb_cv.HandEyeError:
                out[name] = (np.nan, np.nan)
        for name, code in CV2.items():
            R, t = cv2.calibrateHandEye(*scene.cv2_args(), method=code)
            out[name] = errors(geo.make_transform(R, t.ravel()), scene.X_true)
    return out


def table(model, setup, n, scenes, seed0):
    rows = {}
    t0 = time.perf_counter()
    for k in range(scenes):
        for name, e in calibrate_all(scene_of(model, n, setup, seed0 + k), setup).items():
            rows.setdefault(name, []).append(e)
    E = {name: np.array(v) for name, v in rows.items()}
    stats = {name: (np.nanmedian(e[:, 0]), np.nanpercentile(e[:, 0], 90),
                    np.nanmedian(e[:, 1]), np.nanpercentile(e[:, 1], 90),
                    int(np.isnan(e[:, 0]).sum())) for name, e in E.items()}
    print(f"\n### {model}, {setup}, {n} poses, {scenes} scenes (seeds {seed0}-{seed0 + scenes - 1}), "
          f"{time.perf_counter() - t0:.0f} s\n")
    print("| method | rot median [deg] | rot p90 [deg] | trans median [mm] | trans p90 [mm] | failed |")
    print("|---|---|---|---|---|---|")
    for name, (a, b, c, d, f) in stats.items():
        print(f"| {name} | {a:.4f} | {b:.4f} | {c:.3f} | {d:.3f} | {f} |")
    cv = np.array([stats[name][:4] for name in CV2])
    ours = np.array([stats[name][:4] for name in OURS])
    best_cv2 = cv.min(axis=0)
    best_other = np.nanmin(ours, axis=0)
    default = np.array(stats["default"][:4])
    print(f"| best cv2 / default | {best_cv2[0] / default[0]:.2f} | {best_cv2[1] / default[1]:.2f} | "
          f"{best_cv2[2] / default[2]:.2f} | {best_cv2[3] / default[3]:.2f} | |")
    print(f"| best of ours / default | {best_other[0] / default[0]:.2f} | {best_other[1] / default[1]:.2f} | "
          f"{best_other[2] / default[2]:.2f} | {best_other[3] / default[3]:.2f} | |")
    # The refinement of eq. 34 against its own start (above 1: it improved on Park).
    park, refined = np.array(stats["park"][:4]), np.array(stats["nonlinear"][:4])
    print("| park / nonlinear | " + " | ".join(f"{v:.2f}" for v in park / refined) + " | |")
    return stats


def views(model, setup, scenes, seed0, sizes=(10, 20, 40, 80)):
    print(f"\n### median error against the number of views: {model}, {setup}, {scenes} scenes each\n")
    print("| views | default rot [deg] | park rot [deg] | default trans [mm] | park trans [mm] |")
    print("|---|---|---|---|---|")
    for n in sizes:
        d, p = [], []
        for k in range(scenes):
            scene = scene_of(model, n, setup, seed0 + k)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                d.append(errors(axxb_cv.calibrate_hand_eye(scene.T_gripper2base, scene.T_target2cam,
                                                           setup=setup).X, scene.X_true))
                p.append(errors(axxb_cv.calibrate_hand_eye(scene.T_gripper2base, scene.T_target2cam,
                                                           setup=setup, method="park").X, scene.X_true))
        d, p = np.array(d), np.array(p)
        print(f"| {n} | {np.median(d[:, 0]):.4f} | {np.median(p[:, 0]):.4f} | "
              f"{np.median(d[:, 1]):.3f} | {np.median(p[:, 1]):.3f} |")


def model_modes(scene):
    """``robot_error_modes`` of a scene whose robot model is wrong (its DH uncertainty, as a
    robot's accuracy specification gives it), else None."""
    info = scene.noise_model
    if info["robot_noise"] != "kinematic":
        return None
    return dh_error_modes(info["joint_angles"], length_sigma=info["dh_length_sigma"],
                          angle_sigma=info["dh_angle_sigma"],
                          joint_offset_sigma=info["dh_angle_sigma"])


def coverage(model, setup, n, scenes, seed0, modes=False):
    """Predicted / empirical std of the six components of X's right-perturbation error.

    Against the simulated truth, and, where the robot's kinematic model is wrong, also against
    ``scene.X_identifiable`` (the truth with the model error's constant end parts folded in,
    which no data of the nominal model can separate from X).  With ``modes``, scenes with a
    wrong kinematic model are calibrated with their ``robot_error_modes``; the row then also
    gives the median and 90th-percentile rotation and translation errors.
    """
    xi, xi_id, sd, err = [], [], [], []
    for k in range(scenes):
        scene = scene_of(model, n, setup, seed0 + k)
        options = {}
        if modes and model_modes(scene) is not None:
            options["robot_error_modes"] = model_modes(scene)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            r = axxb_cv.calibrate_hand_eye(scene.T_gripper2base, scene.T_target2cam, setup=setup,
                                           **options)
        err.append(errors(r.X, scene.X_true))
        xi.append(geo.se3_log(geo.se3_inverse(scene.X_true) @ r.X))
        xi_id.append(geo.se3_log(geo.se3_inverse(scene.X_identifiable) @ r.X))
        sd.append(np.sqrt(np.diag(r.covariance)))
    xi, xi_id, sd = np.array(xi), np.array(xi_id), np.array(sd)
    predicted = np.sqrt(np.mean(sd ** 2, axis=0))
    ratio = predicted / np.sqrt(np.mean(xi ** 2, axis=0))
    ratio_id = predicted / np.sqrt(np.mean(xi_id ** 2, axis=0))
    cells = " | ".join(f"{v:.2f}" for v in ratio)
    if not np.allclose(xi, xi_id):
        cells = " | ".join(f"{v:.2f} ({w:.2f})" for v, w in zip(ratio, ratio_id))
    if modes:
        e = np.array(err)
        cells += (f" | {np.median(e[:, 0]):.4f} / {np.percentile(e[:, 0], 90):.4f} | "
                  f"{np.median(e[:, 1]):.3f} / {np.percentile(e[:, 1], 90):.3f}")
    print(f"| {model}, {setup}{' + modes' if modes else ''} | {cells} |")
    return ratio, ratio_id


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--scenes", type=int, default=100)
    parser.add_argument("--poses", type=int, default=15)
    parser.add_argument("--seed0", type=int, default=100000)
    parser.add_argument("--setup", choices=["eye_in_hand", "eye_to_hand", "both"], default="both")
    parser.add_argument("--models", nargs="*", default=list(MODELS), choices=list(MODELS))
    parser.add_argument("--views", action="store_true", help="the error against the number of views")
    parser.add_argument("--coverage", action="store_true", help="the covariance's calibration")
    parser.add_argument("--modes", action="store_true",
                        help="with --coverage: also calibrate scenes with a wrong kinematic model "
                             "with their robot_error_modes (dh_error_modes)")
    parser.add_argument("--no-tables", action="store_true", help="skip the accuracy tables")
    args = parser.parse_args()
    setups = ["eye_in_hand", "eye_to_hand"] if args.setup == "both" else [args.setup]
    for setup in setups:
        for model in [] if args.no_tables else args.models:
            table(model, setup, args.poses, args.scenes, args.seed0)
    if args.views:
        for setup in setups:
            views("twist + pnp", setup, max(args.scenes // 4, 10), args.seed0)
    if args.coverage:
        print("\n### predicted / empirical std of X's error (rot x, y, z; trans x, y, z)\n")
        print("| model | wx | wy | wz | vx | vy | vz |")
        print("|---|---|---|---|---|---|---|")
        for setup in setups:
            for model in args.models:
                coverage(model, setup, args.poses, args.scenes, args.seed0)
                if args.modes and model in ("kinematic + pnp", "mixture"):
                    coverage(model, setup, args.poses, args.scenes, args.seed0, modes=True)


if __name__ == "__main__":
    main()
