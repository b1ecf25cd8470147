"""``njit``: compile a law with numba when it is there, else leave it plain Python.

Every kernel of uuvlib (the plant's right-hand side, its RK4 step, the six control laws
and the simulation loop) is written once, as scalar code on floats and small float
arrays, and decorated with :func:`njit`.  With numba installed (a regular dependency)
it is compiled on first use and cached on disk (``cache=True``), so the compile cost
is paid once per machine.  Without numba, or with the environment variable
``NUMBA_DISABLE_JIT=1``, the very same functions run as Python and give the same
numbers, only slower.
"""

from __future__ import annotations

import os
import types

try:  # numba is a dependency, but the package must still work where it cannot be installed
    import numba as _numba
except ImportError:  # pragma: no cover - exercised by the NUMBA_DISABLE_JIT CI job's twin
    _numba = None

#: True when the kernels are compiled (numba importable and not disabled).
ENABLED = _numba is not None and os.environ.get("NUMBA_DISABLE_JIT", "0") in ("", "0")


def njit(fn):
    """Compile ``fn`` in nopython mode with an on-disk cache, or return it unchanged."""
    if _numba is None:
        return fn
    return _numba.njit(cache=True, nogil=True)(fn)


_PLAIN: dict = {}


def on_arrays(fn):
    """The plain-Python version of a compiled function, calling the plain versions of the kernels it uses.

    The kernels are written with arithmetic and ``abs`` only, so their Python source also runs on
    numpy arrays (element-wise, broadcasting), e.g. the drag of a batch or the RK4 step of a batch
    driven by a student's vectorized controller.
    """
    py = getattr(fn, "py_func", None)
    if py is None:
        return fn
    if fn not in _PLAIN:
        glb = dict(py.__globals__)
        plain = types.FunctionType(py.__code__, glb, py.__name__, py.__defaults__, py.__closure__)
        plain.__doc__ = py.__doc__
        _PLAIN[fn] = plain
        # the kernels it calls, by their global names, become plain too
        for name in py.__code__.co_names:
            val = glb.get(name)
            if _numba is not None and isinstance(val, _numba.core.registry.CPUDispatcher):
                glb[name] = on_arrays(val)
    return _PLAIN[fn]
