"""Named motion selectors for ``calibrate_hand_eye(select="ransac")``, found as plug-ins.

The core never imports :mod:`axxb_cv.selection` (it builds on the core, not the other way):
selectors are named through the entry-point group ``axxb_cv.selectors`` of the installed
distributions.  axxb-cv itself declares ``ransac`` (``DualQuaternionRANSAC``), ``vq``
(``VectorQuantizationSelector``) and ``info`` (``InformationSelector``); another distribution can add its own the same way.  A
selector instance can always be passed directly: anything with ``fit(A, B)`` and
``get_support()`` (scikit-learn's ``SelectorMixin`` contract).
"""
from __future__ import annotations

from .errors import InvalidInputError

__all__ = ["GROUP", "selector_names", "make_selector", "selector_label"]

#: The entry-point group of named selectors.
GROUP = "axxb_cv.selectors"


def _entry_points():
    # importlib.metadata is imported here, on the first named selector: its import (email
    # parsing included) is about 17 ms, a third of `import axxb_cv`.
    from importlib.metadata import entry_points

    return {ep.name: ep for ep in entry_points(group=GROUP)}


def selector_names() -> list[str]:
    """The names ``select=`` accepts, from the installed distributions."""
    return sorted(_entry_points())


def make_selector(name: str, *, random_state=None):
    """A new selector of the class registered as ``name``, seeded with ``random_state``.

    Raises
    ------
    InvalidInputError
        For a name no installed distribution registers, listing the ones that are.
    """
    found = _entry_points()
    if name not in found:
        raise InvalidInputError(f"select={name!r}; expected None, one of {sorted(found)}, or a "
                                "selector instance with fit(A, B) and get_support()")
    return found[name].load()(random_state=random_state)


def selector_label(selector) -> str:
    """The registered name of a selector instance's class, or the class name."""
    target = f"{type(selector).__module__}:{type(selector).__qualname__}"
    for name, ep in _entry_points().items():
        if ep.value == target:
            return name
    return type(selector).__name__
