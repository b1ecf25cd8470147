"""The vehicle of the notes, written once: ``f(x, T)`` and one classical RK4 step.

Section 1 (and 9.1, eq. 13)::

    p' = v + v_c
    m v' = -mu1 v|v| - mu2 v|v|^3 + alpha T

``v`` is the velocity relative to the water, ``v_c`` the current.  These functions
are the plant of every simulation path: the compiled loop, the plain Python loop
for a student's controller, and the reference loops of ``benchmarks/``.
"""

from __future__ import annotations

from ._jit import njit


@njit
def drag(v, mu1, mu2):
    """Drag force ``mu1 v|v| + mu2 v|v|^3`` (N) at water-relative velocity ``v`` (m/s)."""
    a = abs(v)
    return mu1 * v * a + mu2 * v * a * a * a


@njit
def f(p, v, T, m, mu1, mu2, alpha, v_c):
    """Right-hand side ``(p', v')`` for the thrust ``T`` (already saturated)."""
    # p' = v + v_c
    p_dot = v + v_c
    # m v' = -mu1 v|v| - mu2 v|v|^3 + alpha T
    v_dot = (alpha * T - drag(v, mu1, mu2)) / m
    return p_dot, v_dot


@njit
def rk4_step(p, v, T, h, m, mu1, mu2, alpha, v_c):
    """One classical Runge-Kutta step of length ``h`` with ``T`` held."""
    k1p, k1v = f(p, v, T, m, mu1, mu2, alpha, v_c)
    k2p, k2v = f(p + h / 2 * k1p, v + h / 2 * k1v, T, m, mu1, mu2, alpha, v_c)
    k3p, k3v = f(p + h / 2 * k2p, v + h / 2 * k2v, T, m, mu1, mu2, alpha, v_c)
    k4p, k4v = f(p + h * k3p, v + h * k3v, T, m, mu1, mu2, alpha, v_c)
    # x += h/6 (k1 + 2 k2 + 2 k3 + k4)
    return (p + h / 6 * (k1p + 2 * k2p + 2 * k3p + k4p),
            v + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v))


@njit
def sat(u, limit):
    """Saturate ``u`` to ``[-limit, limit]``."""
    if u > limit:
        return limit
    if u < -limit:
        return -limit
    return u
