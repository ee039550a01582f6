"""The method registry: the one place where a method is declared, for either problem.

A method is one solver function and one row of :data:`_BUILT_IN` (or one call of
:func:`register_method`), for one of the two problems of :class:`Problem`:

``Problem.HAND_EYE`` (``"hand_eye"``, the default of every function here)
    ``A X = X B``: :func:`axxb_cv.calibrateHandEye`, :func:`axxb_cv.calibrate_hand_eye`,
    :func:`axxb_cv.solve_axxb` and the other hand-eye entry points.
``Problem.ROBOT_WORLD`` (``"robot_world"``)
    ``A_i X = Z B_i``: :func:`axxb_cv.calibrateRobotWorldHandEye` and
    :func:`axxb_cv.calibrate_robot_world_hand_eye` (:mod:`axxb_cv.robot_world`).

Design: one table per problem, in this one module, behind one API that takes ``problem=``
(:func:`get_method`, :func:`methods`, :func:`available_methods`, :func:`method_name`,
:func:`register_method`, :func:`unregister_method`).  The problems need separate tables, as
their names and codes overlap (``"maximum_likelihood"`` is a method of both; 0 is Tsai's
code and Shah's, each OpenCV's own), and share everything else: the row (:class:`Method`),
the lazy loading of solvers, the extras, the checks of a registration, the normalisation of
a constant or a name.  Everything else derives from the rows: the ``CALIB_HAND_EYE_*``
constants (:mod:`axxb_cv.constants`) and the ``CALIB_ROBOT_WORLD_HAND_EYE_*`` ones
(:mod:`axxb_cv._robot_world_constants`), :data:`METHOD_NAMES` and
:data:`ROBOT_WORLD_METHOD_NAMES`, the names every entry point accepts,
:func:`available_methods`, the constants :func:`axxb_cv.patch_cv2` adds to ``cv2``, and for
hand-eye methods the covariance structure (``separable``), the extra a method needs
(``requires``) and how the OpenCV façade forms its motions (``kind``).

Kinds of hand-eye solver (what the function receives; every one works in the normalised
length unit of the motions and returns ``(R (3, 3), t (3,))`` or ``(R, t, extras)``, see
:mod:`axxb_cv.solvers`):

``Kind.PAIRS``
    ``func(motions: PoseMotions, **options)`` on the pair sums of :mod:`axxb_cv._pairs`, without
    forming the motions.
``Kind.MOTIONS``
    ``func(A, B, **options)`` on explicit corresponding motions ``(m, 4, 4)``.
``Kind.SETS``
    ``func(A, B, **options)`` on two unordered motion sets that may differ in length (no
    correspondence); from poses, each stream's consecutive motions.
``Kind.POSES``
    ``func(motions: PoseMotions, **options)`` using the absolute poses; not available from
    relative motions.

A hand-eye solver whose row says ``takes_length_scale=True`` also gets ``length_scale=`` (the
normalised unit, in the input's unit), to convert options and extras that are lengths; one
whose row says ``takes_setup=True`` gets the pythonic entry's ``setup=`` (``"eye_in_hand"`` or
``"eye_to_hand"``), for a noise model of the robot's flange frame.

Kinds of robot-world solver (each receives the absolute poses ``A_i`` = world2cam and ``B_i``
= base2gripper in the input's length unit, and returns ``(X (4, 4), Z (4, 4))`` or ``(X, Z,
extras)`` in it, ``X`` = base2world and ``Z`` = gripper2cam; see
:func:`axxb_cv.solvers.solve_robot_world`):

``Kind.POSES``
    ``func(A, B, **options)`` on the poses ``(n, 4, 4)``.
``Kind.POSE_PARTS``
    ``func(R_A, t_A, R_B, t_B, **options)`` on their rotations ``(n, 3, 3)`` and translations
    ``(n, 3)``.

A robot-world row takes ``requires`` only (the other properties are read by the hand-eye entry
points).  :func:`axxb_cv.calibrate_robot_world_hand_eye` reads these extras when a solver
reports them: ``"covariance_XZ"`` (12, 12), the covariance of ``[xi_X, xi_Z]`` (without it, the
closed forms' first-order covariance is computed), ``"translation_weight"`` (the weight of the
translation equations against the rotation ones in the normalised unit of
:func:`axxb_cv._motions.translation_rms`, for that covariance; 0 when the rotations come from the
rotations alone), ``"scale"`` and ``"scale_std"`` (a camera scale estimated with X and Z), and
``"notes"`` (diagnostics).
"""
from __future__ import annotations

import importlib
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, fields
from enum import Enum
from operator import attrgetter

from .errors import InvalidInputError
from ._optional_dependencies import EXTRAS, has_extra, require_extra

__all__ = ["Problem", "Kind", "KINDS", "Method", "register_method", "unregister_method",
           "get_method", "methods", "available_methods", "method_name", "constant_name",
           "METHOD_NAMES", "ROBOT_WORLD_METHOD_NAMES"]


class Problem(str, Enum):
    """The calibration problem a method solves (module notes)."""

    HAND_EYE = "hand_eye"
    ROBOT_WORLD = "robot_world"


class Kind(str, Enum):
    """What data a solver needs (module notes)."""

    PAIRS = "pairs"
    MOTIONS = "motions"
    SETS = "sets"
    POSES = "poses"
    POSE_PARTS = "pose_parts"


#: The kinds of solver each problem's entry points call (module notes).
KINDS: Mapping[Problem, tuple[Kind, ...]] = {
    Problem.HAND_EYE: (Kind.PAIRS, Kind.MOTIONS, Kind.SETS, Kind.POSES),
    Problem.ROBOT_WORLD: (Kind.POSES, Kind.POSE_PARTS),
}

# The properties of a row that only the hand-eye entry points read.
_HAND_EYE_PROPERTIES = ("separable", "takes_length_scale", "takes_setup", "singular_at_half_turn")


@dataclass(frozen=True)
class _Naming:
    """How a problem's methods are named: in messages, as constants, in the list of a refusal."""

    label: str
    prefix: str
    listed_by: str


_NAMING = {
    Problem.HAND_EYE: _Naming("hand-eye", "calib_hand_eye_", "name"),
    Problem.ROBOT_WORLD: _Naming("robot-world", "calib_robot_world_hand_eye_", "code"),
}


@dataclass(frozen=True)
class Method:
    """One registered method.

    Attributes
    ----------
    name : str
        Lower-case name, accepted by every entry point of its problem (``"park"``).
    code : int
        Its constant (``CALIB_HAND_EYE_*``, ``CALIB_ROBOT_WORLD_HAND_EYE_*``): OpenCV's value
        for OpenCV's methods, 100 and up for ours, clear of OpenCV's range.
    function : str or callable
        The solver, or ``"module:function"`` imported on first use (so that ``import axxb_cv``
        loads no solver it does not call).
    kind : Kind
        One of its problem's :data:`KINDS`.
    separable : bool
        Hand-eye: the rotation is estimated from the rotations alone, then the translation
        given it (decides the structure of the covariance, :mod:`axxb_cv.uncertainty`).
    requires : str or None
        The extra of the distribution the method needs (:data:`axxb_cv._optional_dependencies.EXTRAS`).
    takes_length_scale : bool
        Hand-eye: the solver takes ``length_scale=`` (module notes).
    takes_setup : bool
        Hand-eye: the solver takes ``setup=`` from :func:`axxb_cv.calibrate_hand_eye` (module
        notes).
    singular_at_half_turn : bool
        Hand-eye: the method's parameterisation is singular when X rotates by 180 deg (Tsai's),
        which the entry points check for (:mod:`axxb_cv._consistency`).
    problem : Problem
        The problem it solves, ``Problem.HAND_EYE`` unless said.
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
    problem: Problem = Problem.HAND_EYE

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
_RW = Problem.ROBOT_WORLD
_BUILT_IN = [
    Method("tsai", 0, _S + "_tsai:solve_tsai", Kind.PAIRS, separable=True, singular_at_half_turn=True),
    Method("park", 1, _S + "_park:solve_park", Kind.PAIRS, separable=True),
    Method("horaud", 2, _S + "_horaud:solve_horaud", Kind.PAIRS, separable=True),
    Method("andreff", 3, _S + "_andreff:solve_andreff", Kind.PAIRS),
    Method("daniilidis", 4, _S + "_daniilidis:solve_daniilidis", Kind.PAIRS),
    Method("shiu_ahmad", 100, _S + "_shiu_ahmad:solve_shiu_ahmad", Kind.MOTIONS, separable=True),
    Method("chou_kamel", 101, _S + "_chou_kamel:solve_chou_kamel", Kind.MOTIONS, separable=True),
    Method("kronecker", 102, _S + "_kronecker:solve_kronecker", Kind.MOTIONS, separable=True),
    Method("nonlinear", 103, _S + "_nonlinear:solve_nonlinear", Kind.MOTIONS, takes_length_scale=True),
    Method("polynomial", 104, _S + "_polynomial:solve_polynomial", Kind.MOTIONS, requires="convex",
           takes_length_scale=True),
    Method("convex_kronecker", 105, _S + "_convex:solve_convex_kronecker", Kind.MOTIONS,
           requires="convex", takes_length_scale=True),
    Method("convex_dual_quaternion", 106, _S + "_convex:solve_convex_dual_quaternion", Kind.MOTIONS,
           requires="convex", takes_length_scale=True),
    Method("gradient", 107, _S + "_gradient:solve_gradient", Kind.MOTIONS, takes_length_scale=True),
    Method("batch", 108, _S + "_batch:solve_batch", Kind.SETS, separable=True),
    Method("maximum_likelihood", 109, _S + "_maximum_likelihood:solve_maximum_likelihood",
           Kind.POSES, takes_length_scale=True, takes_setup=True),
    # Robot-world: OpenCV's two with its values, ours from 100 as the hand-eye ones.
    Method("shah", 0, _S + "_shah:solve_shah", Kind.POSE_PARTS, problem=_RW),
    Method("li", 1, _S + "_li:solve_li", Kind.POSE_PARTS, problem=_RW),
    Method("dornaika_horaud", 100, _S + "_dornaika_horaud:solve_dornaika_horaud", Kind.POSE_PARTS,
           problem=_RW),
    Method("maximum_likelihood", 101, _S + "_robot_world_likelihood:solve_maximum_likelihood",
           Kind.POSES, problem=_RW),
]

# One table per problem (module notes): name -> Method and code -> Method, in registration order.
_BY_NAME: dict[Problem, dict[str, Method]] = {p: {} for p in Problem}
_BY_CODE: dict[Problem, dict[int, Method]] = {p: {} for p in Problem}


def _problem(problem) -> Problem:
    """``problem`` as a :class:`Problem` (its value or the member)."""
    try:
        return Problem(problem)
    except ValueError:
        raise InvalidInputError(
            f"problem={problem!r}; expected one of {[p.value for p in Problem]}") from None


def register_method(name: str, code: int, function, kind, *, problem=Problem.HAND_EYE,
                    **properties) -> Method:
    """Add a method to every entry point of its problem.

    Parameters
    ----------
    name : str
        Lower-case identifier, new for its problem.
    code : int
        Its constant, new for its problem (use 1000 and up for methods outside the library).
    function : callable or str
        The solver (see :class:`Method` and the module notes for its signature).
    kind : Kind or str
        One of the problem's :data:`KINDS`.
    problem : Problem or str, default "hand_eye"
        ``"hand_eye"`` (``A X = X B``) or ``"robot_world"`` (``A_i X = Z B_i``).
    **properties
        ``requires``; for a hand-eye method also ``separable``, ``takes_length_scale``,
        ``takes_setup``, ``singular_at_half_turn``.

    Returns
    -------
    Method

    Raises
    ------
    InvalidInputError
        A name or code already taken in the problem, a name that is not a lower-case
        identifier, an unknown problem, kind or extra, a kind or property the problem's entry
        points do not use.
    """
    problem = _problem(problem)
    by_name, by_code = _BY_NAME[problem], _BY_CODE[problem]
    if not (isinstance(name, str) and name.isidentifier() and name == name.lower()):
        raise InvalidInputError(f"method name {name!r}: expected a lower-case identifier")
    if not isinstance(code, int) or isinstance(code, bool):
        raise InvalidInputError(f"method code {code!r}: expected an int")
    if name in by_name or code in by_code:
        taken = by_name.get(name) or by_code.get(code)
        raise InvalidInputError(f"method {name!r} ({code}): the name or code is taken by {taken.name!r} "
                                f"({taken.code})")
    kinds = KINDS[problem]
    try:
        known = Kind(kind)
    except ValueError:
        known = None
    if known not in kinds:
        raise InvalidInputError(f"kind={kind!r}; expected one of {[k.value for k in kinds]}")
    requires = properties.get("requires")
    if requires is not None and requires not in EXTRAS:
        raise InvalidInputError(f"requires={requires!r}; expected one of {sorted(EXTRAS)}")
    if problem is not Problem.HAND_EYE:
        unused = [p for p in _HAND_EYE_PROPERTIES if properties.get(p)]
        if unused:
            raise InvalidInputError(f"{unused}: properties of hand-eye methods only; a "
                                    f"{_NAMING[problem].label} method takes requires= alone")
    method = Method(name, code, function, known, problem=problem, **properties)
    by_name[name] = method
    by_code[code] = method
    return method


def unregister_method(name: str, problem=Problem.HAND_EYE) -> None:
    """Remove a method added with :func:`register_method` (built-in ones stay)."""
    problem = _problem(problem)
    if (problem, name) in _BUILT_IN_NAMES:
        raise InvalidInputError(f"method {name!r} is built in and cannot be removed")
    method = _BY_NAME[problem].pop(name)
    del _BY_CODE[problem][method.code]


for _m in _BUILT_IN:
    # every property of the row (a property left out here would silently take its default)
    register_method(_m.name, _m.code, _m.function, _m.kind,
                    **{f.name: getattr(_m, f.name) for f in fields(_m)
                       if f.name not in ("name", "code", "function", "kind")})
_BUILT_IN_NAMES = frozenset((m.problem, m.name) for m in _BUILT_IN)


def get_method(name: str, problem=Problem.HAND_EYE) -> Method:
    """The :class:`Method` of a lower-case name (see :func:`method_name` for other forms)."""
    try:
        table = _BY_NAME[problem]
    except (KeyError, TypeError):
        table = _BY_NAME[_problem(problem)]
    return table[name]


def methods(problem=Problem.HAND_EYE) -> tuple[Method, ...]:
    """Every registered method of a problem, in registration order."""
    return tuple(_BY_NAME[_problem(problem)].values())


def available_methods(problem=Problem.HAND_EYE) -> list[str]:
    """Names of a problem's registered methods whose optional dependencies are installed."""
    return [m.name for m in methods(problem) if m.is_available()]


def constant_name(method: Method) -> str:
    """The name of a method's constant (``CALIB_HAND_EYE_PARK``, ``CALIB_ROBOT_WORLD_HAND_EYE_LI``)."""
    return (_NAMING[method.problem].prefix + method.name).upper()


def method_name(method, problem=Problem.HAND_EYE) -> str:
    """Normalise a method given as a constant or a name to its lower-case name.

    Parameters
    ----------
    method : int or str
        Hand-eye: ``cv2.CALIB_HAND_EYE_PARK``, ``1``, ``"park"``, ``"PARK"`` or
        ``"CALIB_HAND_EYE_PARK"``; robot-world: ``CALIB_ROBOT_WORLD_HAND_EYE_LI``, ``1``,
        ``"li"``, ``"LI"`` or ``"CALIB_ROBOT_WORLD_HAND_EYE_LI"``.  Not a bool (nor does cv2
        take one).
    problem : Problem or str, default "hand_eye"

    Raises
    ------
    InvalidInputError
        For an unknown method (``cv2.calibrateHandEye`` silently returns the identity there,
        ``cv2.calibrateRobotWorldHandEye`` zero matrices), listing the valid ones.  A known
        method whose extra is missing is accepted here; calling it raises with the
        ``pip install`` line.
    """
    problem = _problem(problem)
    by_name, naming = _BY_NAME[problem], _NAMING[problem]
    name = None
    if isinstance(method, str):
        name = method.strip().lower()
        if name.startswith(naming.prefix):
            name = name[len(naming.prefix):]
    elif not isinstance(method, bool) and hasattr(method, "__index__"):
        try:
            found = _BY_CODE[problem].get(int(method.__index__()))
        except (TypeError, AttributeError):
            found = None
        name = found.name if found is not None else None
    if name is None or name not in by_name:
        listed = sorted(by_name.values(), key=attrgetter(naming.listed_by))
        raise InvalidInputError(
            f"method={method!r} is not a known {naming.label} method; expected one of "
            + ", ".join(f"{m.name!r} ({m.code})" for m in listed)
        )
    return name


class _MethodNames(Mapping):
    """``{code: name}`` of every registered method of a problem, read live from the registry."""

    def __init__(self, problem: Problem):
        self._codes = _BY_CODE[problem]

    def __getitem__(self, code) -> str:
        return self._codes[code].name

    def __iter__(self) -> Iterator[int]:
        return iter(list(self._codes))

    def __len__(self) -> int:
        return len(self._codes)

    def __repr__(self) -> str:
        return repr(dict(self))


#: constant value -> lower-case name, for every registered hand-eye method.
METHOD_NAMES: Mapping[int, str] = _MethodNames(Problem.HAND_EYE)
#: constant value -> lower-case name, for every registered robot-world method.
ROBOT_WORLD_METHOD_NAMES: Mapping[int, str] = _MethodNames(Problem.ROBOT_WORLD)
