"""The library's warnings and who hears them: per context, not per process.

The library warns through :func:`warn`.  Outside any :func:`recorded_warnings` or
:func:`ignored_warnings` block that is :func:`warnings.warn`, and the user's filters
decide.  Inside one, the warning goes to the innermost block that takes it (kept in its list,
or dropped) through a :class:`contextvars.ContextVar`: threads and asyncio tasks each have
their own blocks, so runs in threads of one process each record their own warnings without
touching the process's warning filters and hook, which :func:`warnings.catch_warnings`
replaces for every thread at once (before Python 3.14) and which concurrent blocks would
leave scrambled.  Other libraries' warnings are not ours to route: they reach Python's
machinery as usual.  A new thread starts with an empty context, so a block does not reach
into threads started inside it (the library's worker threads, numeric kernels and image
detection, do not warn).
"""
from __future__ import annotations

import contextlib
import contextvars
import sys
import warnings

__all__ = ["warn", "recorded_warnings", "ignored_warnings"]


class _Record:
    def __init__(self, parent):
        self.parent, self.caught = parent, []

    def takes(self, category) -> bool:
        return True


class _Ignore:
    def __init__(self, parent, category):
        self.parent, self.category, self.caught = parent, category, None

    def takes(self, category) -> bool:
        return issubclass(category, self.category)


_LISTENER: contextvars.ContextVar = contextvars.ContextVar("axxb_cv_warning_listener", default=None)


def warn(message, category=UserWarning, stacklevel: int = 1) -> None:
    """:func:`warnings.warn` for the library: the innermost block of this context that takes it hears it.

    Parameters
    ----------
    message : str or Warning
        A :class:`Warning` instance keeps its own category (and attributes such as ``kind``).
    category : type of Warning
    stacklevel : int
        As :func:`warnings.warn`'s, counted from the caller of this function.
    """
    if isinstance(message, Warning):
        category = type(message)
    listener = _LISTENER.get()
    while listener is not None and not listener.takes(category):
        listener = listener.parent
    if listener is None:
        warnings.warn(message, category, stacklevel=stacklevel + 1)
        return
    if listener.caught is None:
        return
    try:
        frame = sys._getframe(stacklevel)
        where = (frame.f_code.co_filename, frame.f_lineno)
    except ValueError:  # a stacklevel beyond the stack: as warnings.warn, the interpreter's
        where = ("sys", 1)
    instance = message if isinstance(message, Warning) else category(message)
    listener.caught.append(warnings.WarningMessage(instance, category, *where))


@contextlib.contextmanager
def recorded_warnings():
    """Record the library's warnings of this context in a list (as :class:`warnings.WarningMessage`).

    Every warning is recorded, repeats included (as under the ``"always"`` filter); none is
    shown.
    """
    listener = _Record(_LISTENER.get())
    token = _LISTENER.set(listener)
    try:
        yield listener.caught
    finally:
        _LISTENER.reset(token)


@contextlib.contextmanager
def ignored_warnings(category=Warning):
    """Drop the library's warnings of ``category`` (and its subclasses) in this context.

    Warnings of other categories go on to the enclosing block, or to :func:`warnings.warn`.
    """
    token = _LISTENER.set(_Ignore(_LISTENER.get(), category))
    try:
        yield
    finally:
        _LISTENER.reset(token)
