"""``njit``: compile a law with numba when it is there, else leave it plain Python.

Every kernel of uuvlib (the plant's right-hand side, its RK4 step, the six control laws
and the simulation loop) is written once, as scalar code on floats and small float
arrays, and decorated with :func:`njit`.  With numba installed (a regular dependency)
it is compiled on first use and cached on disk (``cache=True``), so the compile cost
is paid once per machine.  Without numba, or with the environment variable
``NUMBA_DISABLE_JIT=1``, the very same functions run as Python and give the same
numbers, only slower.

Where numba cannot cache (an install in a read-only folder for a user without a writable
home or ``NUMBA_CACHE_DIR``: numba refuses ``cache=True`` with "no locator available"),
the kernels are compiled in memory instead: the package works, and one line on stderr
says why every new Python process compiles them again (:data:`CACHE_PROBLEM`).

The simulation loop (:mod:`uuvlib.simulation`) is one compiled function per law, into which
numba copies the law (``inline=True``: ``inline="always"``) and LLVM the small kernels it
calls, so that the law, the plant and the RK4 step are straight-line code in the loop.
:func:`block_lane` is what lets the loop hand a law the memory of one vehicle of a batch without a copy.
"""

from __future__ import annotations

import hashlib
import os
import sys
import types

try:  # numba is a dependency, but the package must still work where it cannot be installed
    import numba as _numba
except ImportError:  # pragma: no cover - exercised by the NUMBA_DISABLE_JIT CI job's twin
    _numba = None

#: True when the kernels are compiled (numba importable and not disabled).
ENABLED = _numba is not None and os.environ.get("NUMBA_DISABLE_JIT", "0") in ("", "0")

#: None, or why numba cannot cache the compiled kernels on disk here (they are compiled in memory).
CACHE_PROBLEM = None


def _no_cache(exc):
    """Note, once, that the kernels are compiled in memory (numba found no writable cache location)."""
    global CACHE_PROBLEM
    if CACHE_PROBLEM is None:
        CACHE_PROBLEM = str(exc)
        print("uuvlib: numba cannot cache compiled code here (no writable __pycache__, home or NUMBA_CACHE_DIR), "
              "so each new Python process compiles the kernels again (slower start); set NUMBA_CACHE_DIR to a "
              "writable folder to cache them", file=sys.stderr)


#: The modules whose compiled code numba caches as one unit: the loop of a law inlines the law, the
#: plant and the RK4 step, so its cache entry holds code from all of them.
KERNEL_MODULES = ("_jit", "plant", "controllers", "lqr", "mrac", "simulation")
STAMP_NAME = "uuvlib-kernels.stamp"
_stamped = False


def kernel_digest() -> str:
    """A digest of the sources of :data:`KERNEL_MODULES` (what the cached machine code was built from)."""
    h = hashlib.sha256()
    here = os.path.dirname(os.path.abspath(__file__))
    for name in KERNEL_MODULES:
        with open(os.path.join(here, name + ".py"), "rb") as f:
            h.update(f.read())
    return h.hexdigest()[:20]


def _drop_stale_cache(dispatcher):
    """Remove uuvlib's numba cache files when they were built from other sources than these.

    numba keys a cache entry on the source file of the compiled function only: a changed law in
    ``controllers.py`` would leave the cached loop of ``simulation.py``, which inlines it, in use
    (numba's documented limitation, numba/numba#1833). The cache folder carries a stamp, the
    digest of every kernel module; when it differs, uuvlib's entries there are deleted before any
    is loaded, and numba compiles afresh.  Runs once per process, on the first kernel decorated.
    """
    global _stamped
    if _stamped:
        return
    _stamped = True
    folder = getattr(getattr(dispatcher, "_cache", None), "_cache_path", None)
    if not folder:
        return
    stamp = os.path.join(folder, STAMP_NAME)
    digest = kernel_digest()
    try:
        with open(stamp, encoding="ascii") as f:
            if f.read().strip() == digest:
                return
    except OSError:
        pass
    try:
        os.makedirs(folder, exist_ok=True)
        for entry in os.listdir(folder):
            # numba's files are "<module>.<function>-<line>.py<ver>.nbi/.nbc"
            if entry.endswith((".nbi", ".nbc")) and entry.split(".", 1)[0] in KERNEL_MODULES:
                os.remove(os.path.join(folder, entry))
        with open(stamp, "w", encoding="ascii") as f:
            f.write(digest + "\n")
    except OSError:         # a folder we cannot write: numba will not cache there either
        pass


def njit(fn=None, *, inline=False, fastmath=False):
    """Compile ``fn`` in nopython mode with an on-disk cache (in memory where none can be written), or
    return it unchanged without numba.  ``inline=True``: numba inlines it into its compiled callers
    (``inline="always"``); else it is compiled on its own and LLVM inlines it where it is small.
    ``fastmath``: numba's option (a set of LLVM flags), for an entry point only."""
    if fn is None:
        return lambda f: njit(f, inline=inline, fastmath=fastmath)
    if _numba is None:
        return fn
    # error_model="numpy": x / 0 gives inf or nan instead of a ZeroDivisionError check, a branch that would
    # keep the compiler from running vehicles side by side (SIMD); every divisor of the kernels is a
    # validated positive parameter, so the plain-Python path never divides by zero either
    opts = dict(nogil=True, error_model="numpy", inline="always" if inline else "never", fastmath=fastmath)
    if CACHE_PROBLEM is None:
        try:
            dispatcher = _numba.njit(cache=True, **opts)(fn)
            _drop_stale_cache(dispatcher)
            return dispatcher
        except RuntimeError as exc:         # "cannot cache function ...: no locator available for file ..."
            if "cannot cache" not in str(exc):
                raise
            _no_cache(exc)
    return _numba.njit(cache=False, **opts)(fn)


#: Vehicles per block of a batch's per-vehicle arrays (:func:`block_lane`): a multiple of every SIMD width.
BLOCK = 256


def block_lane(A, i):
    """Column ``i`` of a C-contiguous 2-D array with :data:`BLOCK` columns: ``block_lane(A, i)[j]`` is
    ``A[j, i]`` (read and write).  In plain Python this is the numpy view ``A[:, i]``; compiled, a
    pointer and the stride :data:`BLOCK`, a constant, with no allocation (``A`` must have
    :data:`BLOCK` columns: the stride is not read from it).

    The simulation loop keeps each per-vehicle array of a batch (controller memory, signals, state,
    plant) as blocks ``X[block, row, slot]`` of :data:`BLOCK` vehicles and passes the law
    ``block_lane(S[b], l)``, which the law indexes as its own 1-D memory ``s[slot]``.  One row of
    consecutive vehicles is contiguous (what SIMD wants), and every row of a block is a constant
    distance from the others, so the compiler can prove that the law's reads and writes of a
    vehicle's rows do not overlap its neighbours' without a run-time check per pair of rows.  With
    rows ``n`` apart (``n`` known only at run time), a law with many rows (MRAC: 12 memory and 11
    signal rows) needs more such checks than LLVM's vectorizer allows, and its loop stays scalar.
    """
    return A[:, i]


if _numba is not None:
    import operator

    from numba.core import cgutils, types as _nt
    from numba.extending import intrinsic, models, overload, register_model

    class _LaneType(_nt.Type):
        def __init__(self):
            super().__init__(name="uuvlib.lane")

    _LANE = _LaneType()

    @register_model(_LaneType)
    class _LaneModel(models.StructModel):
        def __init__(self, dmm, fe_type):
            super().__init__(dmm, fe_type, [("data", _nt.CPointer(_nt.float64)), ("stride", _nt.intp)])

    @intrinsic
    def _make_block_lane(typingctx, A, i):
        if not (isinstance(A, _nt.Array) and A.ndim == 2 and A.layout == "C" and A.dtype == _nt.float64
                and isinstance(i, _nt.Integer)):
            return None

        def codegen(context, builder, sig, args):
            arr = context.make_array(sig.args[0])(context, builder, args[0])
            ln = cgutils.create_struct_proxy(_LANE)(context, builder)
            ln.data = builder.gep(arr.data, [context.cast(builder, args[1], sig.args[1], _nt.intp)])
            # the row length as a compile-time constant: rows a known distance apart
            ln.stride = context.get_constant(_nt.intp, BLOCK)
            return ln._getvalue()

        return _LANE(A, i), codegen

    def _lane_ptr(context, builder, sig, args):
        ln = cgutils.create_struct_proxy(_LANE)(context, builder, value=args[0])
        j = context.cast(builder, args[1], sig.args[1], _nt.intp)
        return builder.gep(ln.data, [builder.mul(j, ln.stride)])

    @intrinsic
    def _lane_get(typingctx, ln, j):
        def codegen(context, builder, sig, args):
            return builder.load(_lane_ptr(context, builder, sig, args))

        return _nt.float64(ln, j), codegen

    @intrinsic
    def _lane_set(typingctx, ln, j, x):
        def codegen(context, builder, sig, args):
            builder.store(context.cast(builder, args[2], sig.args[2], _nt.float64),
                          _lane_ptr(context, builder, sig, args))
            return context.get_dummy_value()

        return _nt.none(ln, j, x), codegen

    @overload(block_lane)
    def _ov_block_lane(A, i):
        return lambda A, i: _make_block_lane(A, i)

    @overload(operator.getitem)
    def _ov_getitem(ln, j):
        if ln is _LANE and isinstance(j, _nt.Integer):
            return lambda ln, j: _lane_get(ln, j)

    @overload(operator.setitem)
    def _ov_setitem(ln, j, x):
        if ln is _LANE and isinstance(j, _nt.Integer) and isinstance(x, (_nt.Float, _nt.Integer, _nt.Boolean)):
            return lambda ln, j, x: _lane_set(ln, j, x)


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
