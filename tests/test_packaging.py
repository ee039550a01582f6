"""The package as users get it: plain scripts, one import namespace, optional extras.

These run the installed package in fresh interpreters (``python -I``: no script directory,
no user site, no environment variables on sys.path), from a folder outside the checkout, so
that nothing pytest imports or puts on sys.path can hide a missing import.
"""
from __future__ import annotations

import importlib.metadata
import importlib.util
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import axxb_cv
from axxb_cv.errors import InvalidInputError
from axxb_cv.synthetic import random_scene


def run_plain(code: str, tmp_path, timeout=120) -> subprocess.CompletedProcess:
    """``python -I -c code`` in ``tmp_path``; fails the test with its output on a non-zero exit."""
    proc = subprocess.run([sys.executable, "-I", "-c", textwrap.dedent(code)], cwd=tmp_path,
                          capture_output=True, text=True, timeout=timeout)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return proc


PLAIN_SCRIPT = """
    import numpy as np
    import axxb_cv
    from axxb_cv.synthetic import random_scene
    s = random_scene(8, random_state=0)
    R, t = axxb_cv.calibrateHandEye(*s.cv2_args(), method={method})
    assert np.allclose(R, s.R_true, atol=1e-9), R
    r = axxb_cv.calibrate_hand_eye(s.T_gripper2base, s.T_target2cam)
    assert np.allclose(r.X, s.X_true, atol=1e-8)
    print("ok")
"""


@pytest.mark.parametrize("method", ["axxb_cv.CALIB_HAND_EYE_TSAI", "'park'", "'kronecker'"])
def test_a_plain_script_calibrates(method, tmp_path):
    # The four-line user script; it once died with "module 'importlib' has no attribute 'util'"
    # because the suite (and the CLIs) imported importlib.util before it.
    assert run_plain(PLAIN_SCRIPT.format(method=method), tmp_path).stdout.strip() == "ok"


def test_unchanged_cv2_code_after_patch_cv2_catches_our_errors(tmp_path):
    run_plain("""
        import cv2, numpy as np, axxb_cv
        axxb_cv.patch_cv2()
        R = [cv2.Rodrigues(np.array([0.0, 0.0, a]))[0] for a in (0.2, 0.6, 1.0)]
        try:
            cv2.calibrateHandEye(R, [np.zeros(3)] * 3, R, [np.zeros(3)] * 3)
        except cv2.error as exc:
            assert isinstance(exc, axxb_cv.DegenerateMotionError)
        else:
            raise AssertionError("no error on parallel axes")
        axxb_cv.unpatch_cv2()
    """, tmp_path)


def test_no_top_level_name_but_axxb_cv(tmp_path):
    # The repository's selection/ and association/ folders install as axxb_cv.selection and
    # axxb_cv.association; PyPI has a distribution named `selection`, so a top-level
    # `selection` would clash with it.
    run_plain("""
        import sys
        import axxb_cv, axxb_cv.selection, axxb_cv.association, axxb_cv.association._cli
        from axxb_cv.selection import DualQuaternionRANSAC
        stray = [m for m in sys.modules if m.split('.')[0] in ('selection', 'association')]
        assert not stray, stray
        for name in ('selection', 'association'):
            try:
                __import__(name)
            except ModuleNotFoundError:
                pass
            else:
                raise AssertionError(f'top-level {name} is importable')
    """, tmp_path)
    assert _installed_top_level_names() == {"axxb_cv"}


def _installed_top_level_names() -> set:
    """The top-level import names the installed distribution provides."""
    finders = [m for name, m in sys.modules.items()
               if name.startswith("__editable___axxb_cv") and hasattr(m, "MAPPING")]
    if finders:   # an editable install: setuptools' finder maps names to the checkout's folders
        return {name.split(".")[0] for f in finders for name in f.MAPPING}
    files = importlib.metadata.distribution("axxb-cv").files or []
    # RECORD also lists the .dist-info folder and the console script (in ../../../bin).
    return {f.parts[0] for f in files
            if f.parts and not (f.parts[0].endswith(".dist-info") or f.parts[0] in ("..", "__pycache__"))}


def test_metadata_a_user_sees():
    meta = importlib.metadata.metadata("axxb-cv")
    assert meta["License-Expression"] == "BSD-3-Clause" or "BSD" in (meta["License"] or "")
    urls = meta.get_all("Project-URL") or []
    assert any(u.lower().startswith("homepage") for u in urls), urls
    extras = set(meta.get_all("Provides-Extra"))
    assert {"opencv", "convex", "plot", "kalman", "all", "test"} <= extras
    requires = " ".join(meta.get_all("Requires-Dist"))
    # The core never pulls in an OpenCV distribution (it would replace the user's cv2),
    # nor the heavy one-feature libraries.
    core = [r for r in meta.get_all("Requires-Dist") if "extra ==" not in r]
    assert not any(r.lower().startswith(("opencv", "cvxpy", "matplotlib", "filterpy", "clarabel"))
                   for r in core), core
    assert "tqdm" in requires


# --------------------------------------------------------------- missing extras
def _scene():
    return random_scene(8, random_state=0)


@pytest.mark.parametrize("method", ["polynomial", "convex_kronecker", "convex_dual_quaternion"])
def test_a_method_whose_extra_is_missing_names_the_install_line(method, monkeypatch):
    monkeypatch.setitem(sys.modules, "cvxpy", None)          # as if not installed
    assert method not in axxb_cv.available_methods()
    s = _scene()
    with pytest.raises(InvalidInputError, match=r'pip install "axxb-cv\[convex\]"'):
        axxb_cv.calibrate_hand_eye(s.T_gripper2base, s.T_target2cam, method=method)
    with pytest.raises(InvalidInputError, match=r'axxb-cv\[convex\]'):
        axxb_cv.calibrateHandEye(*s.cv2_args(), method=method)


def test_kalman_without_filterpy_names_the_install_line(monkeypatch):
    monkeypatch.setitem(sys.modules, "filterpy", None)
    monkeypatch.setitem(sys.modules, "filterpy.kalman", None)
    s = _scene()
    A = np.linalg.inv(s.T_gripper2base[1:]) @ s.T_gripper2base[:-1]
    B = s.T_target2cam[1:] @ np.linalg.inv(s.T_target2cam[:-1])
    with pytest.raises(InvalidInputError, match=r'axxb-cv\[kalman\]'):
        axxb_cv.OnlineHandEye("kalman").update(A, B)


def test_patch_cv2_without_opencv_names_the_install_line(monkeypatch):
    monkeypatch.setitem(sys.modules, "cv2", None)
    with pytest.raises(InvalidInputError, match=r'axxb-cv\[opencv\]'):
        axxb_cv.patch_cv2()


def test_the_core_works_without_opencv(tmp_path):
    # No OpenCV at all: the errors are plain ValueErrors, every solver still works.
    run_plain("""
        import sys
        sys.modules['cv2'] = None            # as if no OpenCV distribution were installed
        import numpy as np, axxb_cv
        from axxb_cv.synthetic import random_scene
        assert axxb_cv.HandEyeError.__bases__ == (ValueError,)
        s = random_scene(8, random_state=0)
        R, t = axxb_cv.calibrateHandEye(*s.cv2_args(), method='park')
        assert np.allclose(R, s.R_true, atol=1e-9)
    """, tmp_path)


def test_every_subpackage_of_the_checkout_is_installed():
    # An explicit package list in pyproject.toml misses a new subpackage silently (an editable
    # install still finds it); the regular install CI tests would then fail to import it.
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    folders = {"axxb_cv." + p.parent.name for p in (root / "axxb_cv").glob("*/__init__.py")}
    folders |= {"axxb_cv.selection", "axxb_cv.association"}     # mapped from the root folders
    missing = sorted(name for name in folders if importlib.util.find_spec(name) is None)
    assert not missing, f"not installed: {missing} (add them to [tool.setuptools] packages)"


def test_helper_modules_of_the_tests_shadow_no_installed_package():
    # pytest puts tests/ first on sys.path, so a helper module there named like an installed
    # top-level package (tests/datasets.py and Hugging Face `datasets`, say) would hide it from
    # every test.  The helpers carry this project's prefix instead: axxb_testing, axxb_datasets.
    from pathlib import Path

    helpers = {p.stem for p in Path(__file__).resolve().parent.glob("*.py")
               if not p.stem.startswith("test_") and p.stem != "conftest"}
    assert helpers and all(name.startswith("axxb_") for name in helpers), sorted(helpers)
    installed = set(importlib.metadata.packages_distributions())
    assert not helpers & installed, sorted(helpers & installed)
