"""Errors that reach the user, and the process exit codes that go with them.

Every error a user can cause names the field, the value given and what is accepted, so the fix is obvious
without reading the source. The CLI maps ``InputError`` to exit code 2 and any other ``TerrasimError`` to 1.
"""

from __future__ import annotations

import contextlib

EXIT_OK = 0
EXIT_FAILURE = 1
EXIT_INVALID_INPUT = 2


class TerrasimError(Exception):
    """Base class of the errors terrasim raises on purpose."""


class InputError(TerrasimError, ValueError):
    """An input outside its documented domain: a scene field, a CLI option, a function argument.

    Args:
        field: dotted name of the input (``soil.n``, ``--load``, ``wheel.width``).
        value: the value that was given.
        accepted: what is accepted, in words (``"> 0"``, ``"in [0, 1)"``, ``"one of front, rear"``).
    """

    def __init__(self, field: str, value: object, accepted: str):
        self.field = field
        self.value = value
        self.accepted = accepted
        super().__init__(f"{field} = {shown(value)}: accepted {accepted}")


def shown(value: object) -> str:
    """A value as the user wrote it: ``1.5``, ``'abc'``, ``[0.1, 0.2]``; a NumPy scalar or array as the plain number
    or list it holds (its repr, ``np.float64(1.5)``, names a type the user never typed)."""
    return repr(_plain(value))


def _plain(value: object) -> object:
    if hasattr(value, "dtype") and hasattr(value, "tolist"):  # a NumPy scalar or array (without importing NumPy)
        return value.tolist()
    if isinstance(value, (list, tuple)):
        return type(value)(_plain(item) for item in value)
    if isinstance(value, dict):
        return {key: _plain(item) for key, item in value.items()}
    return value


@contextlib.contextmanager
def named_as(options: dict[str, str]):
    """Inside, an ``InputError`` on one of ``options``' keys (a function's argument, ``cell_size``) is raised again
    on its value (the command-line option that gave it, ``--cell-size``): the user reads the name they typed."""
    try:
        yield
    except InputError as error:
        if error.field not in options:
            raise
        raise InputError(options[error.field], error.value, error.accepted) from None


class BackendUnavailableError(TerrasimError):
    """A kernel backend or device was asked for but is not installed or not present (never a silent fallback)."""


def check_range(
    field: str,
    value: float,
    *,
    low: float | None = None,
    high: float | None = None,
    low_open: bool = False,
    high_open: bool = False,
) -> float:
    """Return ``value`` if it lies in the interval, else raise ``InputError`` naming the field and the interval.

    Non-finite values are always rejected.
    """
    import math

    try:
        number = float(value)
    except (TypeError, ValueError):
        raise InputError(field, value, _interval_text(low, high, low_open, high_open)) from None
    ok = math.isfinite(number)
    if ok and low is not None:
        ok = number > low if low_open else number >= low
    if ok and high is not None:
        ok = number < high if high_open else number <= high
    if not ok:
        raise InputError(field, value, _interval_text(low, high, low_open, high_open))
    return number


def _interval_text(low, high, low_open, high_open) -> str:
    if low is not None and high is not None:
        return f"a number in {'(' if low_open else '['}{low:g}, {high:g}{')' if high_open else ']'}"
    if low is not None:
        return f"a number {'>' if low_open else '>='} {low:g}"
    if high is not None:
        return f"a number {'<' if high_open else '<='} {high:g}"
    return "a finite number"
