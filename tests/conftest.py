"""Shared test configuration.

The suite tests the installed package (``pip install -e ".[test]"`` for development, a
regular install in CI): ``axxb_cv.selection`` and ``axxb_cv.association`` exist only there,
since the repository keeps their folders beside ``axxb_cv/``.  ``python -m pytest`` from the
checkout puts the checkout first on ``sys.path`` and would import the bare folder instead, so
the README's command is ``pytest``; this file says so instead of failing on every test.
"""
from __future__ import annotations

import importlib.util
import sys

import pytest

if importlib.util.find_spec("axxb_cv") is None or importlib.util.find_spec("axxb_cv.selection") is None:
    pytest.exit("axxb_cv is not installed (or is imported from the checkout without its "
                "subpackages): run `python3 -m pip install -e '.[test]'` and then `pytest -q` "
                "(not `python -m pytest`, which puts the checkout first on sys.path)", returncode=4)

#: Top-level names that must never be imported: the repository's folders install inside axxb_cv.
FORBIDDEN_TOP_LEVEL = ("selection", "association")


@pytest.fixture(scope="session")
def eth_streams():
    """The real ETH recording (``tests/data/ethz_robot_arm_real_streams``) as the
    ``(hand, eye)`` PoseStreams named "hand" and "eye"; skips with the reason when absent.

    The hand stream is gripper2base at ~50 Hz, the eye stream **cam2target** at ~30 Hz
    (FORMAT.txt).  Shared read-only by the tests of realign and of the time offset.
    """
    from axxb_cv.association import PoseStream
    from axxb_datasets import load_eth_streams, require

    require("eth")
    t_hand, T_hand, t_eye, T_eye = load_eth_streams()
    return PoseStream(t_hand, T_hand, name="hand"), PoseStream(t_eye, T_eye, name="eye")


@pytest.fixture(autouse=True, scope="session")
def no_stray_top_level_packages():
    """After the whole suite, nothing may have imported ``selection`` or ``association``."""
    yield
    stray = sorted(m for m in sys.modules if m.split(".")[0] in FORBIDDEN_TOP_LEVEL)
    assert not stray, f"imported as top-level packages: {stray}; import axxb_cv.selection / axxb_cv.association"
