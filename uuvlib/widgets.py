"""Live sliders on top of :func:`uuvlib.simulate` and :class:`uuvlib.plotting.StepFigure`.

>>> ex = uv.widgets.StepExplorer(uv.PID, panels=("p", "v", "thrust", "integrator"))
>>> ex                        # in a notebook with %matplotlib widget
>>> ex.sliders["kp"].value = 60   # from code: the figure and readout update

Moving a slider builds the controller and the true vehicle from the slider
values, re-simulates, and updates the one persistent figure with
``line.set_data`` and ``draw_idle``.  A bad combination (a diverging run, an
impossible gain) shows a message in the readout instead of raising.
"""

from __future__ import annotations

import html
from dataclasses import dataclass

import numpy as np

from .controllers import PID, Backstepping, FeedbackLinearization, SlidingMode
from .lqr import LQR
from .mrac import MRAC
from .params import VehicleParams
from .plotting import StepFigure
from .simulation import SimulationDiverged, simulate


@dataclass(frozen=True)
class Slider:
    """A slider spec: ``name`` is the keyword it feeds; ``log`` uses a FloatLogSlider (min/max are exponents)."""

    name: str
    label: str
    min: float
    max: float
    step: float
    default: float
    log: bool = False


def _identity(values):
    return dict(values)


def _lqr_kwargs(values):
    return {"Q": np.diag([values["q_I"], 0.0, values["q_v"]]), "R": values["R"]}


def _mrac_kwargs(values):
    g = values["gamma_scale"]
    return {"Q": np.diag([values["q_I"], 0.0, values["q_v"]]), "R": values["R"], "nu": values["nu"],
            "Gamma": (g * 1e3, g * 1e6, g * 1e7),
            "theta_max": (values["theta_max_u"], values["theta_max_1"], values["theta_max_2"]),
            "e0": values["e0"]}


#: Gain sliders of each chapter, and how slider values become constructor keywords.
SPECS = {
    PID: ((Slider("kp", "k_p [N/m]", 0.0, 120.0, 1.0, 40.0),
           Slider("ki", "k_i [N/(m·s)]", 0.0, 40.0, 0.5, 8.0),
           Slider("kd", "k_d [N·s/m]", 0.0, 150.0, 1.0, 40.0)), _identity),
    Backstepping: ((Slider("k1", "k₁ [1/s]", 0.1, 5.0, 0.05, 1.0),
                    Slider("k2", "k₂ [1/s]", 0.1, 10.0, 0.1, 2.0)), _identity),
    FeedbackLinearization: ((Slider("k1", "k₁ = ω_n² [1/s²]", 0.05, 6.0, 0.05, 1.0),
                             Slider("k2", "k₂ = 2ζω_n [1/s]", 0.1, 6.0, 0.05, 1.8)), _identity),
    SlidingMode: ((Slider("k_s", "k_s [1/s]", 0.1, 5.0, 0.05, 1.0),
                   Slider("beta0", "β₀ [N]", 0.5, 40.0, 0.5, 5.0),
                   Slider("eps", "ε [m/s]", 0.005, 0.5, 0.005, 0.05)), _identity),
    LQR: ((Slider("q_I", "Q₁₁ (x_I)", -2.0, 3.0, 0.1, np.log10(2.0), log=True),
           Slider("q_v", "Q₃₃ (v)", -1.0, 4.0, 0.1, np.log10(200.0), log=True),
           Slider("R", "R [1/N²]", -4.0, 0.0, 0.1, np.log10(0.02), log=True)), _lqr_kwargs),
    MRAC: ((Slider("q_I", "Q₁₁ (x_I)", -2.0, 3.0, 0.1, np.log10(2.0), log=True),
            Slider("q_v", "Q₃₃ (v)", -1.0, 4.0, 0.1, np.log10(200.0), log=True),
            Slider("R", "R [1/N²]", -4.0, 0.0, 0.1, np.log10(0.02), log=True),
            Slider("nu", "ν", -4.0, 0.0, 0.1, -3.0, log=True),
            Slider("gamma_scale", "Γ / Γ_default", -4.0, 1.0, 0.1, 0.0, log=True),
            Slider("theta_max_u", "Θ̄_u", 0.05, 2.0, 0.05, 0.6),
            Slider("theta_max_1", "Θ̄_1 (v|v|)", 1.0, 100.0, 1.0, 60.0),
            Slider("theta_max_2", "Θ̄_2 (v|v|³)", 1.0, 100.0, 1.0, 40.0),
            Slider("e0", "dead zone e₀", 0.0, 0.01, 0.0005, 0.0)), _mrac_kwargs),
}

#: Sliders for the true vehicle, the currents, the thrust limit and the step.
PLANT_SLIDERS = (
    Slider("dm", "m error [%]", -20.0, 20.0, 1.0, 0.0),
    Slider("dmu1", "μ₁ error [%]", -20.0, 20.0, 1.0, 0.0),
    Slider("dmu2", "μ₂ error [%]", -20.0, 20.0, 1.0, 0.0),
    Slider("dalpha", "α error [%]", -20.0, 20.0, 1.0, 0.0),
    Slider("v_c", "true v_c [m/s]", -1.5, 1.5, 0.05, 0.0),
    Slider("v_c_hat", "believed v_c [m/s]", -1.5, 1.5, 0.05, 0.0),
    Slider("T_max", "T_max [N]", 5.0, 100.0, 1.0, 50.0),
    Slider("step", "step r [m]", -20.0, 20.0, 0.5, 1.0),
)

#: Extra panel per chapter: what that chapter is about.
DEFAULT_PANELS = {
    PID: ("p", "v", "thrust", "integrator"),
    Backstepping: ("p", "zeta", "thrust"),
    FeedbackLinearization: ("p", "v", "thrust", "nu"),
    SlidingMode: ("p", "v", "thrust", "s"),
    LQR: ("p", "v", "thrust", "integrator"),
    MRAC: ("p", "thrust", "x_ref", "theta_hat"),
}


def make_slider(spec: Slider, continuous_update=True):
    """An ipywidgets slider for ``spec``."""
    import ipywidgets as W

    common = dict(description=spec.label, continuous_update=continuous_update,
                  style={"description_width": "11em"}, layout=W.Layout(width="26em"))
    if spec.log:
        return W.FloatLogSlider(value=10 ** spec.default, base=10, min=spec.min, max=spec.max, step=spec.step,
                                readout_format=".3g", **common)
    return W.FloatSlider(value=spec.default, min=spec.min, max=spec.max, step=spec.step,
                         readout_format=".3g", **common)


class StepExplorer:
    """Sliders for one controller's gains and the true vehicle; one live step-response figure.

    Parameters
    ----------
    controller_cls : one of the six controller classes
    panels : panels of the figure (default: the chapter's, see DEFAULT_PANELS)
    t_final : float, s
    Ts : float, s
    model : VehicleParams
        What the controller believes (the "believed v_c" slider overrides ``v_c``).
    fixed : dict
        Constructor keywords that no slider sets (e.g. ``antiwindup="notes"``).
    continuous_update : bool
        Re-simulate while dragging (True) or on release.

    Attributes
    ----------
    sliders : dict name -> slider (gains first, then the plant's)
    figure : StepFigure
    readout : ipywidgets.HTML with the metrics, or the error message
    result : the last SimResult (None after an error)
    """

    def __init__(self, controller_cls, panels=None, t_final=30.0, Ts=0.01, model=None, fixed=None,
                 continuous_update=True, figsize=(8.0, 6.5)):
        import ipywidgets as W

        if controller_cls not in SPECS:
            raise ValueError(f"controller_cls must be one of {[c.__name__ for c in SPECS]}; got {controller_cls!r}")
        self.controller_cls = controller_cls
        self.gain_specs, self._to_kwargs = SPECS[controller_cls]
        self.t_final, self.Ts = t_final, Ts
        self.model = VehicleParams() if model is None else model
        self.fixed = dict(fixed or {})
        self.sliders = {s.name: make_slider(s, continuous_update) for s in self.gain_specs + PLANT_SLIDERS}
        self.figure = StepFigure(panels or DEFAULT_PANELS[controller_cls], figsize=figsize,
                                 title=controller_cls.name)
        self.readout = W.HTML()
        self.result = None
        self.error = None
        self.n_updates = 0
        for s in self.sliders.values():
            s.observe(self._on_change, names="value")
        gains = W.VBox([self.sliders[s.name] for s in self.gain_specs])
        plant = W.VBox([self.sliders[s.name] for s in PLANT_SLIDERS])
        canvas = self.figure.fig.canvas
        if isinstance(canvas, W.DOMWidget):
            self._out = None
            view = canvas
        else:   # not the ipympl backend: redraw into an Output area
            self._out = W.Output()
            view = self._out
        self.widget = W.VBox([W.HBox([gains, plant]), view, self.readout])
        self.refresh()

    # pure part: slider values -> (controller, plant, reference)
    def values(self) -> dict:
        """Current slider values (log sliders give the value, not the exponent)."""
        return {k: float(s.value) for k, s in self.sliders.items()}

    def build(self, values=None):
        """``(controller, plant, step)`` for the slider ``values`` (default: the current ones)."""
        v = self.values() if values is None else values
        model = self.model.replace(v_c=v["v_c_hat"], T_max=v["T_max"])
        gains = self._to_kwargs({s.name: v[s.name] for s in self.gain_specs})
        ctrl = self.controller_cls(model, self.Ts, **gains, **self.fixed)
        base = self.model
        plant = base.replace(m=base.m * (1 + v["dm"] / 100), mu1=base.mu1 * (1 + v["dmu1"] / 100),
                             mu2=base.mu2 * (1 + v["dmu2"] / 100), alpha=base.alpha * (1 + v["dalpha"] / 100),
                             v_c=v["v_c"], T_max=v["T_max"])
        return ctrl, plant, v["step"]

    def run(self, values=None):
        ctrl, plant, step = self.build(values)
        return simulate(ctrl, plant, reference=step, t_final=self.t_final)

    def refresh(self):
        """Re-simulate with the current values and update the figure and readout."""
        self.n_updates += 1
        try:
            res = self.run()
        except (ValueError, TypeError, SimulationDiverged) as exc:
            self.result, self.error = None, str(exc)
            self.readout.value = f"<span style='color:#b00'>⚠ {html.escape(str(exc))}</span>"
            return
        self.result, self.error = res, None
        self.figure.update(res)
        self.readout.value = f"<code>{res.metrics().summary()}</code>"
        if self._out is not None:
            from IPython.display import display
            self._out.clear_output(wait=True)
            with self._out:
                display(self.figure.fig)

    def _on_change(self, change):
        self.refresh()

    def _ipython_display_(self):
        from IPython.display import display
        display(self.widget)
