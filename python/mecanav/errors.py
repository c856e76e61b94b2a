"""Errors raised by the Python layer: each names the argument and the allowed range."""

from __future__ import annotations


class MecanavError(Exception):
    """Base class of every mecanav error."""


class InputError(MecanavError, ValueError):
    """A value outside its allowed range. ``name`` is the argument or key, ``allowed`` the range."""

    def __init__(self, name: str, value, allowed: str, detail: str = ""):
        self.name = name
        self.value = value
        self.allowed = allowed
        shown = repr(value)
        if isinstance(value, int) and len(shown) > 24:  # a 400-digit integer: its ends and its length
            shown = f"{shown[:10]}...{shown[-6:]} ({len(shown.lstrip('-'))} digits)"
        msg = f"{name} = {shown} is not allowed: expected {allowed}"
        if detail:
            msg += f" ({detail})"
        super().__init__(msg)


class Terminated(KeyboardInterrupt):
    """SIGTERM or SIGHUP arrived (raised by :mod:`mecanav.cli`'s handler); a KeyboardInterrupt so
    that every Ctrl-C clean-up path runs. ``signum`` is the signal's number."""

    def __init__(self, signum: int):
        import signal

        super().__init__(signal.Signals(signum).name)
        self.signum = signum


class OutputError(MecanavError, OSError):
    """Writing an output failed (disk full, permissions, a path that went away); the message
    names the option, the file and the reason."""


def finite(name: str, value, allowed: str = "a finite number") -> float:
    """``value`` as a finite float, else :class:`InputError` naming ``name`` and ``allowed``."""
    import math

    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(name, value, allowed) from None
    if not math.isfinite(v):
        raise InputError(name, value, allowed)
    return v


def check_status(status: int, function: str, argument_ranges: dict[str, str] | None = None,
                 value=None) -> None:
    """Raise :class:`InputError` for a non-zero core status code of ``function``.

    The error names the Python argument(s) (the keys of ``argument_ranges``) with their allowed
    ranges and ``value``, and the status's meaning; the C function and the status code are not
    in the message (they are in the exception's ``function`` and ``status`` attributes).
    """
    if status == 0:
        return
    from . import _native

    what = _native.ffi.string(_native.lib.mn_status_str(status)).decode()
    ranges = argument_ranges or {"arguments": "valid arguments"}
    name = ", ".join(ranges)
    allowed = "; ".join(f"{k}: {v}" for k, v in ranges.items()) if len(ranges) > 1 else next(iter(ranges.values()))
    err = InputError(name, value, allowed, what)
    err.function = function
    err.status = status
    raise err
