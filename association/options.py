"""The one map from option names to ``axxb-realign`` flags, and messages that name options both ways.

A message that tells its reader which option to change has two readers: a Python caller,
who writes ``realign(hand, eye, eye_convention='cam2target')``, and a command-line user,
who types ``axxb-realign HAND EYE --eye-convention cam2target``.  The library builds such
messages from parts (:func:`hinted`): plain text, :class:`OptionHint` (an option and
possibly a value), and text for one audience only (:func:`library_only`, e.g. a keyword the
command line does not have; :func:`cli_only`).
The result is a :class:`HintedText`, a ``str`` in the library's spelling, so Python code
that prints, compares or matches it sees ``eye_convention='cam2target'``;
:func:`cli_text` renders the same message with the flags of :data:`FLAGS`, which is also
where ``axxb-realign``'s parser takes its flag names from.

Example::

    >>> from axxb_cv.association.options import cli_text, hint, hinted
    >>> m = hinted("try ", hint("eye_convention", "cam2target"), " or raise ", hint("max_offset"))
    >>> str(m)
    "try eye_convention='cam2target' or raise max_offset"
    >>> cli_text(m)
    'try --eye-convention cam2target or raise --max-offset'
"""
from __future__ import annotations

import argparse

import math
import re
from dataclasses import dataclass

__all__ = ["FLAGS", "STREAM_FLAGS", "SWITCHES", "SWITCH_VALUES", "OptionHint", "HintedText", "hint", "hinted", "library_only", "cli_only",
           "flag", "render", "cli_text", "message_of", "format_value"]

#: Library keyword -> ``axxb-realign`` flag.  The positional stream arguments of
#: :func:`axxb_cv.association.realign` map to the command's metavars.
FLAGS = {
    "format": "--format",
    "eye_convention": "--eye-convention",
    "setup": "--setup",
    "method": "--method",
    "max_offset": "--max-offset",
    "delta": "--delta",
    "subsample": "--subsample",
    "max_pairs": "--max-pairs",
    "time_scale": "--time-scale",
    "estimate_scale": "--estimate-scale",
    "clock_model": "--clock-drift",
    "columns": "--columns",
    "hand": "HAND",
    "eye": "EYE",
}
#: Options whose flag is a switch (no value): ``estimate_scale=True`` is ``--estimate-scale``,
#: ``clock_model='offset+drift'`` is ``--clock-drift``.
SWITCHES = frozenset({"estimate_scale", "clock_model"})
#: The value of each switch's keyword that its flag stands for (any other value is the
#: command without the flag).
SWITCH_VALUES = {"estimate_scale": True, "clock_model": "offset+drift"}
#: Options the command line sets per stream: ``(keyword, stream) -> flag``.  A library
#: caller passes the keyword to the ``read_poses`` call of that stream.
STREAM_FLAGS = {
    ("time_scale", "hand"): "--hand-time-scale",
    ("time_scale", "eye"): "--eye-time-scale",
    ("columns", "hand"): "--hand-columns",
    ("columns", "eye"): "--eye-columns",
}
STYLES = ("library", "cli")


class _NoValue:
    """The value of a hint that only names its option (a singleton, also through pickle)."""

    def __repr__(self):
        return "<no value>"

    def __reduce__(self):
        return "_NO_VALUE"


_NO_VALUE = _NoValue()


def format_value(value, style: str = "library") -> str:
    """``value`` as the reader would type it: ``'cam2target'`` / ``cam2target``, ``1e-9``, ``20``."""
    if isinstance(value, str):
        return repr(value) if style == "library" else value
    if isinstance(value, float) and math.isfinite(value):
        # 12 significant digits hide the rounding of products such as 1e-9 * 1e9; the
        # exponent loses its padding (1e-09 -> 1e-9) to read like what one types.
        mantissa, exponent = f"{value:.11e}".split("e")
        exponent = int(exponent)
        if -4 <= exponent < 6:
            return f"{value:.12g}"
        return f"{mantissa.rstrip('0').rstrip('.')}e{exponent}"  # 1e-9, not 1e-09
    return repr(value) if style == "library" else str(value)


def flag(name: str, stream: str | None = None) -> str:
    """The flag of the library keyword ``name`` (for one ``stream`` when the command line splits it)."""
    if stream is not None and (name, stream) in STREAM_FLAGS:
        return STREAM_FLAGS[(name, stream)]
    return FLAGS[name]


@dataclass(frozen=True)
class OptionHint:
    """An option, possibly with the value to give it, inside a message.

    Attributes
    ----------
    name : str
        The library keyword, a key of :data:`FLAGS`.
    value : object
        The value to suggest; absent for a hint that only names the option.
    stream : {"hand", "eye"} or None
        The stream the option is for, when the command line has one flag per stream
        (:data:`STREAM_FLAGS`); None for both, or unknown.
    """

    name: str
    value: object = _NO_VALUE
    stream: str | None = None

    def render(self, style: str = "library", stream: str | None = None) -> str:
        """``name=value`` (library) or ``--flag value`` (cli); ``stream`` fills in an unknown one."""
        if style not in STYLES:
            raise ValueError(f"style={style!r}; expected one of {STYLES}")
        has_value = self.value is not _NO_VALUE
        if style == "library":
            return f"{self.name}={format_value(self.value)}" if has_value else self.name
        text = flag(self.name, self.stream or stream)
        if self.name in SWITCHES and has_value:
            return text if _is_on(self.name, self.value) else f"no {text}"
        if has_value and text.startswith("--"):
            return f"{text} {format_value(self.value, 'cli')}"
        return text


@dataclass(frozen=True)
class _StyleOnly:
    text: str
    style: str


def library_only(text: str) -> _StyleOnly:
    """Text shown to Python callers only, e.g. one naming a keyword the command line does not have."""
    return _StyleOnly(text, "library")


def cli_only(text: str) -> _StyleOnly:
    """Text shown on the command line only (what a Python caller has no use for)."""
    return _StyleOnly(text, "cli")


def _is_on(name: str, value) -> bool:
    """Whether ``name=value`` is what the switch ``name``'s flag stands for."""
    on = SWITCH_VALUES[name]
    return value is on if isinstance(on, bool) else value == on


def _flatten(parts):
    for p in parts:
        if isinstance(p, HintedText):
            yield from p.parts
        elif isinstance(p, (OptionHint, _StyleOnly)):
            yield p
        else:
            yield str(p)


# ``name=value`` of an option of FLAGS in a plain message (one from axxb_cv itself, e.g.
# "pass setup='eye_to_hand'"): the keyword must be followed by "=", so that English words
# such as "format" or "setup" in a sentence are left alone.
_KEYWORD = re.compile(r"(?<![\w.-])(" + "|".join(sorted((n for n, f in FLAGS.items() if f.startswith("--")),
                                                        key=len, reverse=True))
                      + r")=('[^']*'|\"[^\"]*\"|[^\s,;:)\]]+)")


def _translate_plain(text: str, stream: str | None) -> str:
    """Plain text with every ``name=value`` of :data:`FLAGS` turned into ``--flag value``."""
    def flag_of(m):
        value = m.group(2)
        if value[:1] in "'\"" and value[-1:] == value[:1]:
            value = value[1:-1]
        name = m.group(1)
        if name in SWITCHES:
            on = SWITCH_VALUES[name]
            text = flag(name, stream)
            return text if value == (str(on) if isinstance(on, bool) else on) else f"no {text}"
        return f"{flag(m.group(1), stream)} {value}"
    return _KEYWORD.sub(flag_of, text)


def _render(parts, style: str, stream: str | None = None) -> str:
    out = []
    for p in parts:
        if isinstance(p, OptionHint):
            out.append(p.render(style, stream))
        elif isinstance(p, _StyleOnly):
            if style == p.style:
                out.append(p.text)
        else:
            out.append(_translate_plain(p, stream) if style == "cli" else p)
    return "".join(out)


class HintedText(str):
    """A message in the library's spelling that can be rendered with the command's flags.

    It is a ``str`` (the library rendering), so it prints, compares and pickles like one;
    :meth:`render` (or :func:`cli_text`) gives the flag spelling.  ``kind`` optionally
    names what the message is about (``"time_unit"``, ``"swapped_streams"``) for code that
    sorts messages.
    """

    parts: tuple
    kind: str | None

    def __new__(cls, parts=(), kind=None):
        if isinstance(parts, str):
            parts = (parts,)
        flat = tuple(_flatten(parts))
        obj = super().__new__(cls, _render(flat, "library"))
        obj.parts = flat
        obj.kind = kind
        return obj

    def render(self, style: str = "library", stream: str | None = None) -> str:
        """The message in ``style`` (``"library"`` or ``"cli"``); see :meth:`OptionHint.render`."""
        return _render(self.parts, style, stream)

    def __reduce__(self):
        return (HintedText, (self.parts, self.kind))


def hint(name: str, value=_NO_VALUE, *, stream: str | None = None) -> OptionHint:
    """An :class:`OptionHint`; ``name`` must be a key of :data:`FLAGS` (a typo fails at once)."""
    if name not in FLAGS:
        raise KeyError(f"{name!r} is not an option of FLAGS; add it there first")
    if stream is not None and stream not in ("hand", "eye"):
        raise ValueError(f"stream={stream!r}; expected 'hand', 'eye' or None")
    return OptionHint(name, value, stream)


def hinted(*parts, kind: str | None = None) -> HintedText:
    """A :class:`HintedText` from text, :class:`OptionHint`, :func:`library_only` / :func:`cli_only`
    and HintedText parts."""
    return HintedText(parts, kind)


def message_of(x):
    """The message carried by an exception or warning (a HintedText when it has one), else ``str(x)``."""
    if isinstance(x, str):
        return x
    if isinstance(x, BaseException) and len(x.args) == 1 and isinstance(x.args[0], HintedText):
        return x.args[0]
    return str(x)


def render(x, style: str = "library", stream: str | None = None) -> str:
    """The message of ``x`` (a str, HintedText, exception or warning) in ``style``."""
    m = message_of(x)
    if isinstance(m, HintedText):
        return m.render(style, stream)
    return _translate_plain(str(m), stream) if style == "cli" else str(m)


def cli_text(x, stream: str | None = None) -> str:
    """``x``'s message with the command's flags (``--eye-convention cam2target``).

    The hints of a HintedText are rendered as flags; in plain text (messages of
    :mod:`axxb_cv` itself, which knows nothing of the command line) each ``name=value``
    of an option of :data:`FLAGS` becomes ``--flag value``.

    ``stream`` (``"hand"`` or ``"eye"``) is the file a message came from, for hints that
    did not say which stream they are about (``read_poses`` does not know its role).
    """
    return render(x, "cli", stream)


def _nonnegative_int(meaning: str):
    """An argparse type: a whole number >= 0, the error saying what it counts."""
    def parse(text):
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
        if value < 0:
            raise argparse.ArgumentTypeError(f"{value}: expected {meaning}")
        return value
    return parse


#: ``--workers N``: the type of both commands' worker counts.
_workers = _nonnegative_int("0 (this process) or a number of workers")
