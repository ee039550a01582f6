"""Who hears the library's warnings: the innermost block of the caller's context, else Python.

- Outside any block a library warning is an ordinary Python warning (the user's filters apply).
- ``recorded_warnings`` keeps every warning of its context, repeats included, and shows none;
  ``ignored_warnings(category)`` drops that category and passes the others outwards.
- Blocks belong to a thread (a context): concurrent runs each record their own warnings, and
  the process's warning filters and hook are never touched.
"""
from __future__ import annotations

import threading
import warnings

import pytest

from axxb_cv._warning_context import ignored_warnings, recorded_warnings, warn
from axxb_cv.errors import HandEyeWarning


class _Kinded(HandEyeWarning):
    kind = "test_kind"


def test_outside_a_block_it_is_a_python_warning_at_the_callers_line():
    with pytest.warns(HandEyeWarning, match="plain") as caught:
        warn("plain", HandEyeWarning, stacklevel=1)
    assert caught[0].filename == __file__


def test_a_record_keeps_every_warning_with_its_category_and_attributes():
    with recorded_warnings() as caught:
        for _ in range(3):
            warn("again", HandEyeWarning)
        warn(_Kinded("kinded"))
    assert [str(w.message) for w in caught] == ["again"] * 3 + ["kinded"]
    assert caught[-1].category is _Kinded and caught[-1].message.kind == "test_kind"
    assert caught[0].filename == __file__


def test_an_ignore_drops_its_category_and_passes_the_others_outwards():
    with recorded_warnings() as outer:
        with ignored_warnings(HandEyeWarning):
            warn("dropped", _Kinded)
            warn("kept", UserWarning)
        with recorded_warnings() as inner:
            warn("inner only", HandEyeWarning)
    assert [str(w.message) for w in outer] == ["kept"]
    assert [str(w.message) for w in inner] == ["inner only"]


def test_an_ignore_without_a_record_lets_other_categories_reach_python():
    with ignored_warnings(HandEyeWarning), pytest.warns(UserWarning, match="through"):
        warn("not ours to drop", HandEyeWarning)
        warn("goes through", UserWarning)


def test_threads_record_their_own_warnings_and_leave_the_process_filters_alone():
    filters, hook = list(warnings.filters), warnings.showwarning
    barrier = threading.Barrier(4)
    got = {}

    def run(k):
        with recorded_warnings() as caught:
            barrier.wait()  # all four blocks open at once
            for i in range(50):
                warn(f"{k}:{i}", HandEyeWarning)
            barrier.wait()
        got[k] = [str(w.message) for w in caught]

    threads = [threading.Thread(target=run, args=(k,)) for k in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert got == {k: [f"{k}:{i}" for i in range(50)] for k in range(4)}
    assert warnings.filters == filters and warnings.showwarning is hook
