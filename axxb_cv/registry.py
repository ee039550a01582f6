"""The method registry: the one place where a hand-eye method is declared.

A method is one solver function and one row of :data:`_BUILT_IN` (or one call of
:func:`register_method`).  Everything else derives from the rows: the ``CALIB_HAND_EYE_*``
constants and ``METHOD_NAMES`` (:mod:`axxb_cv.constants`), the names every entry point accepts,
:func:`available_methods`, the covariance structure (``separable``), the extra a method needs
(``requires``) and how the OpenCV façade forms its motions (``kind``).

Kinds of solver (what the function receives; every solver works in the normalised length unit
of the motions and returns ``(R (3, 3), t (3,))`` or ``(R, t, extras)``, see
:mod:`axxb_cv.solvers`):

``Kind.PAIRS``
    ``func(motions: PoseMotions, **options)`` on the pair sums of :mod:`axxb_cv.pairs`, without
    forming the motions.
``Kind.MOTIONS``
    ``func(A, B, **options)`` on explicit corresponding motions ``(m, 4, 4)``.
``Kind.SETS``
    ``func(A, B, **options)`` on two unordered motion sets that may differ in length (no
    correspondence); from poses, each stream's consecutive motions.
``Kind.POSES``
    ``func(motions: PoseMotions, **options)`` using the absolute poses; not available from
    relative motions.

A solver whose row says ``takes_length_scale=True`` also gets ``length_scale=`` (the normalised
unit, in the input's unit), to convert options and extras that are lengths; one whose row says
``takes_setup=True`` gets the pythonic entry's ``setup=`` (``"eye_in_hand"`` or
``"eye_to_hand"``), for a noise model of the robot's flange frame.
"""
from __future__ import annotations

import importlib
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, fields
from enum import Enum

from .errors import InvalidInputError
from .optional_dependencies import EXTRAS, has_extra, require_extra

__all__ = ["Kind", "Method", "register_method", "unregister_method", "get_method", "methods",
           "available_methods", "method_name", "METHOD_NAMES"]


class Kind(str, Enum):
    """What data a solver needs (module notes)."""

    PAIRS = "pairs"
    MOTIONS = "motions"
    SETS = "sets"
    POSES = "poses"


@dataclass(frozen=True)
class Method:
    """One registered hand-eye method.

    Attributes
    ----------
    name : str
        Lower-case name, accepted by every entry point (``"park"``).
    code : int
        Its ``CALIB_HAND_EYE_*`` constant: OpenCV's value for OpenCV's five, 100 and up for
        ours, clear of OpenCV's range.
    function : str or callable
        The solver, or ``"module:function"`` imported on first use (so that ``import axxb_cv``
        loads no solver it does not call).
    kind : Kind
    separable : bool
        The rotation is estimated from the rotations alone, then the translation given it
        (decides the structure of the covariance, :mod:`axxb_cv.uncertainty`).
    requires : str or None
        The extra of the distribution the method needs (:data:`axxb_cv.optional_dependencies.EXTRAS`).
    takes_length_scale : bool
        The solver takes ``length_scale=`` (module notes).
    takes_setup : bool
        The solver takes ``setup=`` from :func:`axxb_cv.calibrate_hand_eye` (module notes).
    singular_at_half_turn : bool
        The method's parameterisation is singular when X rotates by 180 deg (Tsai's), which
        the entry points check for (:mod:`axxb_cv.consistency`).
    """

    name: str
    code: int
    function: str | Callable
    kind: Kind
    separable: bool = False
    requires: str | None = None
    takes_length_scale: bool = False
    takes_setup: bool = False
    singular_at_half_turn: bool = False

    def load(self) -> Callable:
        """The solver function (imports it, and checks its extra, on first use)."""
        if self.requires is not None:
            require_extra(self.requires, f"method {self.name!r}")
        if callable(self.function):
            return self.function
        module, _, attr = self.function.partition(":")
        loaded = _MODULES.get(module)
        if loaded is None:
            loaded = _MODULES[module] = importlib.import_module(module)
        # (the attribute is read each call: a function replaced in its module is the one called)
        return getattr(loaded, attr)

    def is_available(self) -> bool:
        """Whether the optional libraries the method needs are installed."""
        return self.requires is None or has_extra(self.requires)


# The modules of solvers named "module:function", imported once (the import machinery costs a
# few microseconds a call, a tenth of a small closed form).
_MODULES: dict[str, object] = {}

# name, code, solver, kind, and the properties that differ from the defaults.
_S = "axxb_cv.solvers."
_BUILT_IN = [
    Method("tsai", 0, _S + "tsai:solve_tsai", Kind.PAIRS, separable=True, singular_at_half_turn=True),
    Method("park", 1, _S + "park:solve_park", Kind.PAIRS, separable=True),
    Method("horaud", 2, _S + "horaud:solve_horaud", Kind.PAIRS, separable=True),
    Method("andreff", 3, _S + "andreff:solve_andreff", Kind.PAIRS),
    Method("daniilidis", 4, _S + "daniilidis:solve_daniilidis", Kind.PAIRS),
    Method("shiu_ahmad", 100, _S + "shiu_ahmad:solve_shiu_ahmad", Kind.MOTIONS, separable=True),
    Method("chou_kamel", 101, _S + "chou_kamel:solve_chou_kamel", Kind.MOTIONS, separable=True),
    Method("kronecker", 102, _S + "kronecker:solve_kronecker", Kind.MOTIONS, separable=True),
    Method("nonlinear", 103, _S + "nonlinear:solve_nonlinear", Kind.MOTIONS, takes_length_scale=True),
    Method("polynomial", 104, _S + "polynomial:solve_polynomial", Kind.MOTIONS, requires="convex",
           takes_length_scale=True),
    Method("convex_kronecker", 105, _S + "convex:solve_convex_kronecker", Kind.MOTIONS,
           requires="convex", takes_length_scale=True),
    Method("convex_dual_quaternion", 106, _S + "convex:solve_convex_dual_quaternion", Kind.MOTIONS,
           requires="convex", takes_length_scale=True),
    Method("gradient", 107, _S + "gradient:solve_gradient", Kind.MOTIONS, takes_length_scale=True),
    Method("batch", 108, _S + "batch:solve_batch", Kind.SETS, separable=True),
    Method("maximum_likelihood", 109, _S + "maximum_likelihood:solve_maximum_likelihood",
           Kind.POSES, takes_length_scale=True, takes_setup=True),
]

_BY_NAME: dict[str, Method] = {}
_BY_CODE: dict[int, Method] = {}


def register_method(name: str, code: int, function, kind, **properties) -> Method:
    """Add a method to every entry point.

    Parameters
    ----------
    name : str
        Lower-case identifier, new.
    code : int
        Its constant, new (use 1000 and up for methods outside the library).
    function : callable or str
        The solver (see :class:`Method` and the module notes for its signature).
    kind : Kind or str
    **properties
        ``separable``, ``requires``, ``takes_length_scale``, ``takes_setup``,
        ``singular_at_half_turn``.

    Returns
    -------
    Method

    Raises
    ------
    InvalidInputError
        A name or code already taken, a name that is not a lower-case identifier, an unknown
        kind or extra.
    """
    if not (isinstance(name, str) and name.isidentifier() and name == name.lower()):
        raise InvalidInputError(f"method name {name!r}: expected a lower-case identifier")
    if not isinstance(code, int) or isinstance(code, bool):
        raise InvalidInputError(f"method code {code!r}: expected an int")
    if name in _BY_NAME or code in _BY_CODE:
        taken = _BY_NAME.get(name) or _BY_CODE.get(code)
        raise InvalidInputError(f"method {name!r} ({code}): the name or code is taken by {taken.name!r} "
                                f"({taken.code})")
    try:
        kind = Kind(kind)
    except ValueError:
        raise InvalidInputError(f"kind={kind!r}; expected one of {[k.value for k in Kind]}") from None
    requires = properties.get("requires")
    if requires is not None and requires not in EXTRAS:
        raise InvalidInputError(f"requires={requires!r}; expected one of {sorted(EXTRAS)}")
    method = Method(name, code, function, kind, **properties)
    _BY_NAME[name] = method
    _BY_CODE[code] = method
    return method


def unregister_method(name: str) -> None:
    """Remove a method added with :func:`register_method` (built-in ones stay)."""
    if name in _BUILT_IN_NAMES:
        raise InvalidInputError(f"method {name!r} is built in and cannot be removed")
    method = _BY_NAME.pop(name)
    del _BY_CODE[method.code]


for _m in _BUILT_IN:
    # every property of the row (a property left out here would silently take its default)
    register_method(_m.name, _m.code, _m.function, _m.kind,
                    **{f.name: getattr(_m, f.name) for f in fields(_m)
                       if f.name not in ("name", "code", "function", "kind")})
_BUILT_IN_NAMES = frozenset(m.name for m in _BUILT_IN)


def get_method(name: str) -> Method:
    """The :class:`Method` of a lower-case name (see :func:`method_name` for other forms)."""
    return _BY_NAME[name]


def methods() -> tuple[Method, ...]:
    """Every registered method, in registration order."""
    return tuple(_BY_NAME.values())


def available_methods() -> list[str]:
    """Names of the registered methods whose optional dependencies are installed."""
    return [m.name for m in _BY_NAME.values() if m.is_available()]


def method_name(method) -> str:
    """Normalise a method given as a constant or a name to its lower-case name.

    Parameters
    ----------
    method : int or str
        ``cv2.CALIB_HAND_EYE_PARK``, ``1``, ``"park"``, ``"PARK"`` or ``"CALIB_HAND_EYE_PARK"``.

    Raises
    ------
    InvalidInputError
        For an unknown method (cv2 silently returns the identity there), listing the valid
        ones.  A known method whose extra is missing is accepted here; calling it raises
        with the ``pip install`` line.
    """
    name = None
    if isinstance(method, str):
        name = method.strip().lower()
        if name.startswith("calib_hand_eye_"):
            name = name[len("calib_hand_eye_"):]
    elif hasattr(method, "__index__"):
        try:
            found = _BY_CODE.get(int(method.__index__()))
        except (TypeError, AttributeError):
            found = None
        name = found.name if found is not None else None
    if name is None or name not in _BY_NAME:
        raise InvalidInputError(
            f"method={method!r} is not a known hand-eye method; expected one of "
            + ", ".join(f"{m.name!r} ({m.code})" for m in sorted(_BY_NAME.values(), key=lambda m: m.name))
        )
    return name


class _MethodNames(Mapping):
    """``{code: name}`` of every registered method, read live from the registry."""

    def __getitem__(self, code) -> str:
        return _BY_CODE[code].name

    def __iter__(self) -> Iterator[int]:
        return iter(list(_BY_CODE))

    def __len__(self) -> int:
        return len(_BY_CODE)

    def __repr__(self) -> str:
        return repr(dict(self))


#: constant value -> lower-case name, for every registered method.
METHOD_NAMES: Mapping[int, str] = _MethodNames()
