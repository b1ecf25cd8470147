"""Step-response metrics of a :class:`~uuvlib.simulate.SimResult`.

Rise time, settling time and overshoot come from ``control.step_info`` applied
to the position relative to its start, with the *reference* as the final value
(so a steady-state error shows up as "did not settle", not as a new target).
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from . import _validate as V


@dataclass(frozen=True)
class StepMetrics:
    """Metrics of one step response (arrays of shape (n,) for a batch).

    Attributes
    ----------
    rise_time : s, 10 % to 90 % of the step (nan if 90 % is never reached)
    settling_time : s, from when ``|p - r|`` stays within ``threshold`` of the
        step size (inf if it is outside at the end: "did not settle")
    overshoot : %, of the step size
    steady_state_error : m, ``p - r`` at the final time
    peak_thrust : N, ``max |T|``
    thrust_effort : N s, ``int |T| dt``
    saturated_time : s, time at ``|T| >= T_max`` of the plant
    settled : bool
    """

    rise_time: float
    settling_time: float
    overshoot: float
    steady_state_error: float
    peak_thrust: float
    thrust_effort: float
    saturated_time: float
    settled: bool

    def as_dict(self):
        return {f.name: getattr(self, f.name) for f in fields(self)}

    def summary(self) -> str:
        """One line of text for a widget readout (single vehicle)."""
        def fmt(x, unit, nd=2):
            return "—" if not np.isfinite(x) else f"{x:.{nd}f} {unit}"
        settle = fmt(self.settling_time, "s") if self.settled else "did not settle"
        return (f"rise {fmt(self.rise_time, 's')} | settling (2 %) {settle} | overshoot {self.overshoot:.1f} % | "
                f"e_ss {self.steady_state_error:+.4f} m | peak |T| {self.peak_thrust:.1f} N | "
                f"saturated {self.saturated_time:.2f} s")


def _one(t, p, T, r_final, T_max, threshold):
    import control as ct

    y = p - p[0]
    step = r_final - p[0]
    dt = np.diff(t, prepend=t[0])
    peak = float(np.max(np.abs(T)))
    effort = float(np.sum(np.abs(T[:-1]) * np.diff(t))) if t.size > 1 else 0.0
    sat_time = float(np.sum(dt[np.abs(T) >= T_max * (1 - 1e-9)]))
    e_final = float(p[-1] - r_final)
    if step == 0.0:
        # regulation: no step to measure; settled if within threshold (of 1 m) at the end
        ok = abs(e_final) < threshold
        return StepMetrics(np.nan, 0.0 if ok else np.inf, 0.0, e_final, peak, effort, sat_time, ok)
    reached = np.any(np.sign(step) * (y - 0.9 * step) >= 0)
    inside = np.abs(y / step - 1.0) < threshold
    settled = bool(inside[-1])
    if reached:
        info = ct.step_info(y, T=t, yfinal=step, SettlingTimeThreshold=threshold)
        rise, overshoot = float(info["RiseTime"]), float(info["Overshoot"])
        settling = float(info["SettlingTime"]) if settled else np.inf
    else:
        rise, overshoot, settling = np.nan, 0.0, np.inf
    return StepMetrics(rise, settling, overshoot, e_final, peak, effort, sat_time, settled)


def step_metrics(result, threshold: float = 0.02) -> StepMetrics:
    """Metrics of the step from ``p(0)`` to the final reference ``r(t_final)``.

    Parameters
    ----------
    result : SimResult
    threshold : float in (0, 1)
        Settling band as a fraction of the step (0.02: the 2 % settling time).
    """
    threshold = V.real_scalar("threshold", threshold, low=0.0, high=1.0, low_open=True, high_open=True)
    t, r_final = result.t, float(result.r[-1])
    T_max = result.plant.T_max
    if result.p.ndim == 1:
        return _one(t, result.p, result.thrust, r_final, float(T_max), threshold)
    Tm = np.broadcast_to(T_max, result.p.shape[:1])
    rows = [_one(t, result.p[i], result.thrust[i], r_final, float(Tm[i]), threshold)
            for i in range(result.p.shape[0])]
    return StepMetrics(**{f.name: np.array([getattr(m, f.name) for m in rows]) for f in fields(StepMetrics)})
