"""Input checks shared by the whole package.

Every public constructor and function checks its arguments here, so that a bad
value gives a ``ValueError`` (or ``TypeError``) that names the parameter and its
allowed range, instead of a traceback from deep inside numpy.
"""

from __future__ import annotations

import numbers

import numpy as np


def _describe(value) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def real_scalar(name: str, value, *, low=None, high=None, low_open=False,
                high_open=False, unit: str = "") -> float:
    """Return ``value`` as a float after checking it is a finite real in range.

    ``low``/``high`` are inclusive unless ``low_open``/``high_open``.  Booleans, strings,
    complex numbers and 0-d arrays of those are refused (``True`` is not 1.0 here).
    """
    allowed = _range_text(low, high, low_open, high_open, unit)
    if isinstance(value, np.ndarray) and value.ndim == 0 and _is_real_dtype(value.dtype):
        value = value.item()
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (numbers.Real, np.floating, np.integer)):
        raise TypeError(f"{name} must be a real number{allowed}; got {type(value).__name__} {_describe(value)}")
    try:
        x = float(value)
    except OverflowError:       # an integer too large for a float
        raise ValueError(f"{name} must be finite{allowed}; got {_describe(value)}") from None
    _check_range(name, np.asarray(x), low, high, low_open, high_open, unit, value)
    return x


def _is_real_dtype(dtype) -> bool:
    """Integers and floats; not booleans, complex, strings or objects."""
    return dtype.kind in "iuf"


def _range_text(low, high, low_open, high_open, unit) -> str:
    u = f" {unit}" if unit else ""
    if low is not None and high is not None:
        lo = "(" if low_open else "["
        hi = ")" if high_open else "]"
        return f" in {lo}{low:g}, {high:g}{hi}{u}"
    if low is not None:
        return f" {'>' if low_open else '>='} {low:g}{u}"
    if high is not None:
        return f" {'<' if high_open else '<='} {high:g}{u}"
    return f" (finite{u})" if u else " (finite)"


def _check_range(name, arr, low, high, low_open, high_open, unit, original, allowed=None):
    allowed = allowed or _range_text(low, high, low_open, high_open, unit)
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite{allowed}; got {_describe(original)}")
    bad = np.zeros(arr.shape, dtype=bool)
    if low is not None:
        bad |= (arr <= low) if low_open else (arr < low)
    if high is not None:
        bad |= (arr >= high) if high_open else (arr > high)
    if np.any(bad):
        raise ValueError(f"{name} must be{allowed}; got {_describe(original)}")


def real_array(name: str, value, *, shape=None, low=None, high=None, low_open=False,
               high_open=False, unit: str = "", ndim=None, allowed=None) -> np.ndarray:
    """Return ``value`` as a float array after checking type, shape and range.

    ``shape`` may contain ``None`` for "any length"; ``ndim`` restricts the
    number of dimensions when ``shape`` is not given.
    """
    what = allowed or " a real number or array of numbers"
    if isinstance(value, (str, bytes, dict, set)) or value is None:
        raise TypeError(f"{name} must be{what}; got {type(value).__name__}")
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError, OverflowError):
        raise TypeError(f"{name} must be{what}; got {_describe(value)}") from None
    if raw.dtype.kind == "O":
        # Python ints too large for int64 land here; anything else that is not a real number is refused
        if not all(isinstance(x, numbers.Real) and not isinstance(x, (bool, np.bool_)) for x in raw.ravel()):
            raise TypeError(f"{name} must be{what}; got {_describe(value)}")
    elif not _is_real_dtype(raw.dtype):
        kind = {"b": "booleans", "c": "complex numbers", "U": "strings", "S": "bytes"}.get(raw.dtype.kind, raw.dtype)
        raise TypeError(f"{name} must be{what}; got {kind}: {_describe(value)}")
    try:
        arr = raw.astype(float)
    except (TypeError, ValueError, OverflowError):
        raise ValueError(f"{name} must be finite{allowed or ''}; got {_describe(value)}") from None
    if shape is not None:
        ok = arr.ndim == len(shape) and all(s is None or s == a for s, a in zip(shape, arr.shape))
        if not ok:
            want = "(" + ", ".join("n" if s is None else str(s) for s in shape) + ("," if len(shape) == 1 else "") + ")"
            raise ValueError(f"{name} must have shape {want}; got shape {arr.shape}")
    elif ndim is not None and arr.ndim not in ((ndim,) if isinstance(ndim, int) else ndim):
        raise ValueError(f"{name} must have {ndim} dimension(s); got shape {arr.shape}")
    _check_range(name, arr, low, high, low_open, high_open, unit, value, allowed)
    return arr


def positive(name, value, unit=""):
    return real_scalar(name, value, low=0.0, low_open=True, unit=unit)


def nonnegative(name, value, unit=""):
    return real_scalar(name, value, low=0.0, unit=unit)


def choice(name, value, options):
    if value not in options:
        raise ValueError(f"{name} must be one of {', '.join(repr(o) for o in options)}; got {_describe(value)}")
    return value
