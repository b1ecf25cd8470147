"""Live sliders on top of :func:`uuvlib.simulate` and :class:`uuvlib.plotting.StepFigure`.

>>> ex = uv.widgets.StepExplorer(uv.PID)      # in a notebook with %matplotlib widget
>>> ex                                        # sliders, the figure and the readout
>>> ex.sliders["kp"].value = 60               # from code: the figure and readout update
>>> uv.widgets.StepExplorer(MyPD, sliders=(uv.widgets.Slider("kp", "k_p [N/m]", 0, 120, 1, 40),))

Moving a slider builds the controller and the true vehicle from the slider
values, re-simulates, and updates the one persistent figure with
``line.set_data`` and ``draw_idle`` (one full frame per update: what the
browser shows is the kernel's figure).  With the uncertainty band on, the
same controller also runs, in one batch call, on the 16 corners of the
+-20 % box around what the controller *believes* (with the true current and
thrust limit of the sliders), and the figure shades their envelope behind
each line; the readout gives the worst case.  The parameter-error sliders
pick one vehicle inside that box: the solid line.  A bad combination (a
diverging run, an impossible gain) shows a message in the readout instead of
raising.

Layout: the sliders and the readout in a column beside the figure (it fits a
1366 px laptop with JupyterLab's file browser open, and a 1024 px window with
it closed); in an output area too narrow for both, the figure moves below the
sliders and the readout below the figure (a CSS container query), never
overlapping and never wider than the output area.  The plant sliders, the
sensor noise (and MRAC's projection bounds) fold into an accordion.
"""

from __future__ import annotations

import asyncio
import math
import copy
import html
import time
from dataclasses import dataclass

import numpy as np

from . import (LQR, MRAC, PID, Backstepping, Controller, FeedbackLinearization, SimulationDiverged, SlidingMode,
               VehicleParams, simulate)
from .plotting import StepFigure


@dataclass(frozen=True)
class Slider:
    """A slider spec: ``name`` is the keyword it feeds; ``label`` shows its unit.

    ``log=True`` makes a logarithmic slider: ``min``, ``max``, ``step`` and ``default``
    are then base-10 exponents, and the label says "(log)".
    """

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


#: Step of the logarithmic sliders, in decades: x1.047 per step, 200-250 values over their 4-5 decades.
#: At 0.1 decade (x1.26) a drag across half the track met 30 values: the curve jumped, and the frame
#: rate while dragging could not exceed the rate of new values (7-8 frames/s in JupyterLab).
LOG_STEP = 0.02

_LQR_SLIDERS = (Slider("q_I", "Q₁₁ [1/(m·s)²]", -2.0, 3.0, LOG_STEP, np.log10(2.0), log=True),
                Slider("q_v", "Q₃₃ [s²/m²]", -1.0, 4.0, LOG_STEP, np.log10(200.0), log=True),
                Slider("R", "R [1/N²]", -4.0, 0.0, LOG_STEP, np.log10(0.02), log=True))

#: Gain sliders of each chapter, and how slider values become constructor keywords.
SPECS = {
    PID: ((Slider("kp", "k_p [N/m]", 0.0, 120.0, 1.0, 40.0),
           # up to 120: the weakest +-20 % corner loses stability near k_i = 85 (Routh with the drag term)
           Slider("ki", "k_i [N/(m·s)]", 0.0, 120.0, 0.5, 8.0),
           Slider("kd", "k_d [N·s/m]", 0.0, 150.0, 1.0, 40.0)), _identity),
    Backstepping: ((Slider("k1", "k₁ [1/s]", 0.1, 5.0, 0.05, 1.0),
                    Slider("k2", "k₂ [1/s]", 0.1, 10.0, 0.1, 2.0)), _identity),
    FeedbackLinearization: ((Slider("k1", "k₁ = ω_n² [1/s²]", 0.05, 6.0, 0.05, 1.0),
                             Slider("k2", "k₂ = 2ζω_n [1/s]", 0.1, 6.0, 0.05, 1.8)), _identity),
    SlidingMode: ((Slider("k_s", "k_s [1/s]", 0.1, 5.0, 0.05, 1.0),
                   Slider("beta0", "β₀ [N]", 0.5, 40.0, 0.5, 5.0),
                   Slider("eps", "ε [m/s]", 0.005, 0.5, 0.005, 0.05)), _identity),
    LQR: (_LQR_SLIDERS, _lqr_kwargs),
    MRAC: (_LQR_SLIDERS + (
        Slider("nu", "ν [–]", -4.0, 0.0, LOG_STEP, -3.0, log=True),
        Slider("gamma_scale", "Γ scale [× default]", -4.0, 1.0, LOG_STEP, 0.0, log=True),
        Slider("theta_max_u", "Θ̄_u [–]", 0.05, 2.0, 0.05, 0.6),
        Slider("theta_max_1", "Θ̄₁ [N·s²/m²]", 1.0, 100.0, 1.0, 60.0),
        Slider("theta_max_2", "Θ̄₂ [N·s⁴/m⁴]", 1.0, 100.0, 1.0, 40.0),
        Slider("e0", "dead zone e₀ [–, on ‖x − x_ref‖]", 0.0, 0.01, 0.0005, 0.0)), _mrac_kwargs),
}

#: Gain sliders folded into an accordion (chapter -> (title, names)).
FOLDED = {MRAC: ("projection bounds Θ̄ and dead zone", ("theta_max_u", "theta_max_1", "theta_max_2", "e0"))}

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

#: The sensor-noise slider: a multiple of (1 cm, 2 cm/s), white noise at Ts on what the controller reads.
NOISE_SLIDER = Slider("noise", "noise [× 1 cm, 2 cm/s]", 0.0, 5.0, 0.1, 0.0)
NOISE_UNIT = (0.01, 0.02)     # m, m/s at noise = 1
NOISE_SEED = 2024             # fixed: the same slider values redraw the same run

#: The laws that use the believed current ``model.v_c`` (in e' = v + v_c, with ``pdot="model"``); for PID,
#: LQR and MRAC the "believed v_c" slider would change nothing and is not shown.  A controller given its
#: own ``sliders=`` keeps it (we cannot know).
USES_BELIEVED_VC = (Backstepping, FeedbackLinearization, SlidingMode)

#: Extra panel per chapter: what that chapter is about.
DEFAULT_PANELS = {
    PID: ("p", "v", "thrust", "integrator"),
    Backstepping: ("p", "zeta", "thrust"),
    FeedbackLinearization: ("p", "v", "thrust", "nu"),
    SlidingMode: ("p", "v", "thrust", "s"),
    LQR: ("p", "v", "thrust", "integrator"),
    MRAC: ("p", "thrust", "x_ref", "theta_hat"),
}

#: How long a slider value from the browser waits for the next one before it is simulated (s).
COALESCE_S = 0.003

#: While a slider is dragged, the readout is updated at most this often (s); at rest always.
READOUT_DRAG_S = 0.25

#: After the sliders rest this long (s), the y-limits are fitted to the data again.
TIGHTEN_S = 0.25

#: Width (px) of the column of sliders.
CONTROLS_WIDTH = 300

#: Width of a slider's label (the rest: the track and the value); a longer label wraps, never cut.
LABEL_WIDTH = "47%"


_BLAS = None


def _blas_setters():
    """``[(get, set)]`` of the OpenBLAS libraries loaded in this process (numpy's, scipy's); Linux only.

    A slider move solves small (3x3) Riccati and Lyapunov problems (LQR, MRAC); with OpenBLAS's
    threads on a busy 2-core machine one such solve took 40-80 ms, on one thread 1-4 ms
    (benchmarks/explorer_kernel.py).
    """
    global _BLAS
    if _BLAS is None:
        _BLAS = []
        try:
            import ctypes
            import re

            import scipy.linalg  # noqa: F401 - loads scipy's own OpenBLAS (the one the solvers use)

            with open("/proc/self/maps") as f:
                libs = sorted(set(re.findall(r"(/\S*openblas\S*\.so\S*)", f.read())))
            for lib in libs:
                dll = ctypes.CDLL(lib)
                for suffix in ("64_", "", "_"):
                    get = getattr(dll, f"scipy_openblas_get_num_threads{suffix}", None) or \
                        getattr(dll, f"openblas_get_num_threads{suffix}", None)
                    put = getattr(dll, f"scipy_openblas_set_num_threads{suffix}", None) or \
                        getattr(dll, f"openblas_set_num_threads{suffix}", None)
                    if get is not None and put is not None:
                        _BLAS.append((get, put))
                        break
        except (OSError, AttributeError):
            pass
    return _BLAS


class _one_blas_thread:
    """Run a refresh on one BLAS thread; the kernel's own setting is restored afterwards."""

    def __enter__(self):
        self.saved = []
        for get, put in _blas_setters():
            n = get()
            if n != 1:
                put(1)
                self.saved.append((put, n))

    def __exit__(self, *exc):
        for put, n in self.saved:
            put(n)


def _lookup(table, cls):
    """``table[k]`` for the first class ``k`` in ``cls``'s MRO (a subclass inherits its parent's entry)."""
    for k in getattr(cls, "__mro__", ()):
        if k in table:
            return table[k]
    return None


def make_slider(spec: Slider, continuous_update=True):
    """An ipywidgets slider for ``spec`` (log sliders say so in their label)."""
    import ipywidgets as W

    label = spec.label + (" (log)" if spec.log else "")
    common = dict(description=label, description_allow_html=False, continuous_update=continuous_update,
                  style={"description_width": LABEL_WIDTH}, layout=W.Layout(width="100%", margin="1px 0"))
    if spec.log:
        s = W.FloatLogSlider(value=10 ** spec.default, base=10, min=spec.min, max=spec.max, step=spec.step,
                             readout_format=".3g", **common)
    else:
        s = W.FloatSlider(value=spec.default, min=spec.min, max=spec.max, step=spec.step, readout_format=".3g",
                          **common)
    s.tooltip = label
    return s


_CSS = """
<style>
.uuv-explorer {{ container-type: inline-size; width: 100%; overflow: visible !important; }}
.uuv-explorer .uuv-grid {{ display: grid !important; grid-template-columns: {cw}px minmax(0, {rw}px);
  grid-template-rows: auto; grid-template-areas: "controls right"; column-gap: 12px;
  row-gap: 4px; align-items: start; justify-content: start; overflow: visible !important; }}
.uuv-explorer .uuv-controls {{ grid-area: controls; min-width: 0; overflow: visible !important; }}
/* two columns: the figure and the readout stay in view (sticky) beside the slider being moved, also when
   an open section makes the column of sliders taller than the view */
.uuv-explorer .uuv-right {{ grid-area: right; min-width: 0; position: sticky; top: 0; align-self: start;
  overflow: visible !important; }}
.uuv-explorer .uuv-readout {{ grid-area: readout; min-width: 0; }}
.uuv-explorer .uuv-figpane {{ grid-area: figpane; min-width: 0; overflow: visible !important; }}
.uuv-explorer .uuv-keyline {{ display: none !important; }}
.uuv-explorer .uuv-figure {{ margin: 0 !important; }}
.uuv-explorer .uuv-figure .jupyter-matplotlib-figure {{ margin: 0; max-width: 100%; }}
.uuv-explorer .widget-slider .widget-label, .uuv-explorer .widget-dropdown .widget-label,
.uuv-explorer .widget-checkbox label {{ white-space: normal; overflow: visible; text-overflow: clip; height: auto;
  line-height: 1.15; overflow-wrap: anywhere; align-self: center; }}
.uuv-explorer .widget-slider, .uuv-explorer .widget-checkbox, .uuv-explorer .widget-dropdown {{ height: auto;
  min-height: var(--jp-widgets-inline-height, 28px); }}
.uuv-explorer .widget-readout {{ min-width: 4.6em; overflow: visible; }}
.uuv-explorer .widget-dropdown select {{ min-width: 0; }}
.uuv-explorer .uuv-readout table {{ border-collapse: collapse; font-size: 13px; line-height: 1.2; width: 100%; }}
.uuv-explorer .uuv-readout th, .uuv-explorer .uuv-readout td {{ padding: 1px 6px 1px 0; text-align: left;
  vertical-align: top; font-weight: normal; }}
.uuv-explorer .uuv-readout thead th {{ font-weight: bold; border-bottom: 1px solid #bbb; }}
.uuv-explorer .uuv-readout tbody th {{ color: #555; white-space: nowrap; }}
.uuv-explorer .uuv-bad {{ color: #b00; }}
.uuv-explorer .uuv-readout .uuv-note {{ color: #555; font-size: 12px; line-height: 1.2; }}
.uuv-explorer .uuv-readout .uuv-stale {{ color: #999; }}
.uuv-explorer .uuv-keyline {{ font-size: 13px; line-height: 1.3; }}
@container (max-width: {wide}px) {{
  /* one column: the figure and a line of key figures stay at the top of the view (sticky) while the
     sliders below them scroll; the figure scales down to the output width; the full table at the end */
  .uuv-explorer .uuv-grid {{ grid-template-columns: minmax(0, 1fr); grid-template-rows: auto auto auto;
    grid-template-areas: "figpane" "controls" "readout"; }}
  .uuv-explorer .uuv-right {{ display: contents !important; position: static; }}
  .uuv-explorer .uuv-figpane {{ position: sticky; top: 0; z-index: 5; background: var(--jp-layout-color0, white);
    padding-bottom: 2px; border-bottom: 1px solid #ddd; }}
  .uuv-explorer .uuv-keyline {{ display: block !important; }}
  .uuv-explorer .uuv-figure, .uuv-explorer .uuv-figure .jupyter-matplotlib-figure,
  .uuv-explorer .uuv-figure .jupyter-matplotlib-canvas-container {{ width: 100% !important; max-width: 100%; }}
  .uuv-explorer .uuv-figure .jupyter-matplotlib-canvas-div {{ width: min(100%, {fw}px) !important;
    height: auto !important; aspect-ratio: {fw} / {fh}; margin: 0 !important; }}
  .uuv-explorer .uuv-figure .jupyter-matplotlib-canvas-div canvas {{ width: 100% !important;
    height: 100% !important; }}
}}
/* JupyterLab's output area clips and scrolls (overflow): let the sticky figure stick to the notebook's view */
.jp-OutputArea:has(.uuv-explorer), .jp-OutputArea-child:has(.uuv-explorer),
.jp-OutputArea-output:has(.uuv-explorer) {{ overflow: visible !important; }}
</style>
"""


class StepExplorer:
    """Sliders for one controller's gains and the true vehicle; one live step-response figure.

    Parameters
    ----------
    controller_cls : a :class:`uuvlib.Controller` subclass
        One of the six (or a subclass of one: it inherits its sliders), or your own
        controller with ``sliders=``; it is built as ``controller_cls(model, Ts, **gains, **fixed)``.
    sliders : sequence of :class:`Slider`, optional
        Gain sliders (their names are constructor keywords).  Default: the chapter's (:data:`SPECS`).
    panels : panels of the figure (default: the chapter's, :data:`DEFAULT_PANELS`; else p, v, thrust)
    t_final : float, s
    Ts : float, s
    model : VehicleParams
        What the controller believes (the "believed v_c" slider overrides ``v_c``).
    fixed : dict
        Constructor keywords that no slider sets (e.g. ``antiwindup="notes"``).
    continuous_update : bool
        Re-simulate while dragging (True) or on release.
    figsize : (float, float), inches
    band : bool or "auto"
        The uncertainty band (the 16 corners of the ``spread`` box around ``model``):
        "auto" (default) turns it on for the built-in laws when they run compiled (numba), off
        with ``NUMBA_DISABLE_JIT=1`` (0.1-0.4 s per update) and for a controller without a SPECS
        entry (a student's controller may not accept arrays).  A checkbox toggles it.
    spread : float in [0, 1)
        Relative size of the box (0.2: the notes' +-20 %).

    Attributes
    ----------
    sliders : dict name -> slider (gains first, then the plant's, then "noise")
    band_toggle : ipywidgets.Checkbox
    pdot_toggle : ipywidgets.Dropdown or None
        ``pdot="model"`` / ``"measured"`` for the laws that have it (Backstepping,
        FeedbackLinearization, SlidingMode), unless ``fixed`` sets it.
    figure : StepFigure
    readout : ipywidgets.HTML with the metrics table, or the error message
    result : the last SimResult (None after an error)
    band_result : the last batch SimResult of the corners (None when off or failed)
    timings : list of dicts, kernel time per update (ms): "run", "band", "plot", "total"
    """

    def __init__(self, controller_cls, panels=None, t_final=30.0, Ts=0.01, model=None, fixed=None,
                 continuous_update=True, figsize=(5.2, 3.8), sliders=None, band="auto", spread=0.2):
        from ._extras import require
        require("notebooks", "ipywidgets")   # a missing ipywidgets: name the extra to install
        import ipywidgets as W

        if not (isinstance(controller_cls, type) and issubclass(controller_cls, Controller)):
            raise TypeError(f"controller_cls must be a uuvlib.Controller subclass (PID, Backstepping, ... or your "
                            f"own); got {controller_cls!r}")
        spec = _lookup(SPECS, controller_cls)
        if sliders is not None:
            sliders = tuple(sliders)
            if not sliders or not all(isinstance(s, Slider) for s in sliders):
                raise TypeError("sliders must be a non-empty sequence of uuvlib.widgets.Slider(name, label, min, "
                                f"max, step, default); got {sliders!r}")
            self.gain_specs, self._to_kwargs = sliders, _identity
        elif spec is not None:
            self.gain_specs, self._to_kwargs = spec
        else:
            raise TypeError(f"{controller_cls.__name__} has no sliders of its own: pass sliders=(uv.widgets.Slider("
                            f"'kp', 'k_p [N/m]', 0, 120, 1, 40), ...), one per constructor keyword; built-in "
                            f"classes with sliders: {[c.__name__ for c in SPECS]}")
        if model is not None and not isinstance(model, VehicleParams):
            raise TypeError(f"model must be a uuvlib.VehicleParams (what the controller believes), e.g. "
                            f"uv.VehicleParams(m=12.0); got {type(model).__name__}")
        if model is not None and model.is_batch:
            raise ValueError(f"model must be a single vehicle (scalar VehicleParams); got a batch of n={model.n}")
        if band not in (True, False, "auto"):
            raise ValueError(f"band must be True, False or 'auto'; got {band!r}")
        names = [s.name for s in self.gain_specs]
        clash = sorted(set(names) & {s.name for s in PLANT_SLIDERS}) or sorted({n for n in names if names.count(n) > 1})
        if clash:
            raise ValueError(f"sliders: names must be unique and not among the plant sliders' "
                             f"{[s.name for s in PLANT_SLIDERS]}; got {clash}")
        self.controller_cls = controller_cls
        self.t_final, self.Ts = t_final, Ts
        self.model = VehicleParams() if model is None else model
        self.model.corners(spread)          # checks spread
        self.spread = float(spread)
        self.fixed = dict(fixed or {})
        self.sliders = {s.name: make_slider(s, continuous_update)
                        for s in self.gain_specs + PLANT_SLIDERS + (NOISE_SLIDER,)}
        # ė from the model (v + believed v_c) or measured (a dirty derivative of p), where the law has both
        import inspect

        self.pdot_toggle = None
        try:
            takes_pdot = "pdot" in inspect.signature(controller_cls.__init__).parameters
        except (TypeError, ValueError):
            takes_pdot = False
        if takes_pdot and "pdot" not in self.fixed:
            self.pdot_toggle = W.Dropdown(options=[("v + believed v_c", "model"),
                                                   ("dirty derivative of p", "measured")],
                                          value="model", description="ṗ in the law: model or measured",
                                          style={"description_width": LABEL_WIDTH},
                                          layout=W.Layout(width="100%", margin="2px 0"))
            self.pdot_toggle.observe(self._believed_vc_state, names="value")
        default_panels = _lookup(DEFAULT_PANELS, controller_cls) or ("p", "v", "thrust")
        self.figure = StepFigure(panels or default_panels, figsize=figsize)
        self.readout = W.HTML(layout=W.Layout(width="100%", margin="0"))
        self.readout.add_class("uuv-readout")
        # the key figures in one line under the figure (shown when the figure is above the sliders)
        self.keyline = W.HTML(layout=W.Layout(width="100%", margin="0"))
        self.keyline.add_class("uuv-keyline")
        #: names of the sliders on screen ("believed v_c" only for the laws that use it)
        self.shown = [s.name for s in self.gain_specs + PLANT_SLIDERS + (NOISE_SLIDER,)
                      if s.name != "v_c_hat" or sliders is not None
                      or _lookup({c: True for c in USES_BELIEVED_VC}, controller_cls)]
        self.result = None
        self.band_result = None
        self.error = None
        self.band_error = None
        self.n_updates = 0
        self._readout_at = -math.inf     # when a drag last updated the readout (perf_counter s); -inf: at rest
        self.n_changes = 0
        self._pending = False
        self.timings = []
        self.rest_timings = []     # ms: the work done once the sliders rest (tighten + the full readout)
        on = band is True
        if band == "auto" and spec is not None and sliders is None:
            # on where the 16 runs are compiled (numba: 4-30 ms with the plot, measured in
            # tests/browser/test_explorer_in_browser.py); with NUMBA_DISABLE_JIT=1 or no numba they
            # cost 0.1-0.4 s, and the band stays off unless asked for
            from . import _jit

            on = bool(_jit.ENABLED)
        self.band_toggle = W.Checkbox(value=on, indent=False, layout=W.Layout(width="100%", margin="2px 0"),
                                      description=f"uncertainty band: 16 corners, ±{100 * self.spread:g} % box")
        for s in self.sliders.values():
            s.observe(self._on_change, names="value")
        self.band_toggle.observe(self._on_change, names="value")
        if self.pdot_toggle is not None:
            self.pdot_toggle.observe(self._on_change, names="value")
        self._believed_vc_state()
        self.widget = self._layout(W, figsize)
        self.refresh()

    def _believed_vc_state(self, change=None):
        """With ṗ measured, the believed current is not used: the slider is disabled and says why."""
        s = self.sliders["v_c_hat"]
        measured = self.fixed.get("pdot") == "measured" or (self.pdot_toggle is not None and
                                                             self.pdot_toggle.value == "measured")
        s.disabled = measured
        s.description = "believed v_c [m/s]" + (" (unused: ṗ measured)" if measured else "")
        s.tooltip = s.description

    # -- layout
    def _layout(self, W, figsize):
        canvas = self.figure.fig.canvas
        if isinstance(canvas, W.DOMWidget):     # ipympl: no "Figure N" header, no toolbar, no footer
            self._out = None
            # (resizable=False together with header_visible=False leaves ipympl 0.10's canvas at 0 x 0 px)
            for trait, value in (("header_visible", False), ("toolbar_visible", False),
                                 ("footer_visible", False)):
                if canvas.has_trait(trait):
                    setattr(canvas, trait, value)
            view = canvas
        else:   # not the ipympl backend: redraw into an Output area
            self._out = W.Output()
            view = self._out
        view.add_class("uuv-figure")
        folded_title, folded = (FOLDED.get(self.controller_cls) or ("", ()))
        folded = [n for n in folded if n in self.sliders and n in {s.name for s in self.gain_specs}]
        gains = W.VBox([self.sliders[s.name] for s in self.gain_specs if s.name not in folded])
        sections = [W.VBox([self.sliders[n] for n in folded])] if folded else []
        titles = [folded_title] if folded else []
        plant = [s.name for s in PLANT_SLIDERS if s.name in self.shown]
        sections.append(W.VBox([self.sliders[n] for n in plant] + [self.sliders["noise"]]))
        titles.append("true vehicle, current, T_max, step, noise")
        fold = W.Accordion(children=sections, selected_index=None, layout=W.Layout(width="100%", margin="2px 0"))
        for i, t in enumerate(titles):
            fold.set_title(i, t)
        self.accordion = fold
        extra = [self.pdot_toggle] if self.pdot_toggle is not None else []
        controls = W.VBox([gains] + extra + [fold, self.band_toggle],
                          layout=W.Layout(width="100%"))
        controls.add_class("uuv-controls")
        dpi = self.figure.fig.dpi
        fig_w = int(round(figsize[0] * dpi))
        fig_h = int(round(figsize[1] * dpi))
        css = W.HTML(_CSS.format(cw=CONTROLS_WIDTH, rw=fig_w + 8, wide=CONTROLS_WIDTH + 12 + fig_w + 8, fw=fig_w,
                                 fh=fig_h),
                     layout=W.Layout(height="0px", margin="0", padding="0", overflow="hidden"))
        pane = W.VBox([view, self.keyline], layout=W.Layout(width="auto"))
        pane.add_class("uuv-figpane")
        right = W.VBox([pane, self.readout], layout=W.Layout(width="auto"))
        right.add_class("uuv-right")
        grid = W.Box([controls, right], layout=W.Layout(width="100%"))
        grid.add_class("uuv-grid")
        root = W.VBox([css, grid], layout=W.Layout(width="100%"))
        root.add_class("uuv-explorer")
        return root

    # -- pure part: slider values -> (controller, plant, reference)
    def values(self) -> dict:
        """Current slider values (log sliders give the value, not the exponent)."""
        return {k: float(s.value) for k, s in self.sliders.items()}

    def values_default(self) -> dict:
        return {s.name: (10 ** s.default if s.log else s.default)
                for s in self.gain_specs + PLANT_SLIDERS + (NOISE_SLIDER,)}

    def build(self, values=None):
        """``(controller, plant, step)`` for the slider ``values`` (default: the current ones)."""
        v = self.values() if values is None else values
        model = self.model.replace(v_c=v["v_c_hat"], T_max=v["T_max"])
        gains = self._to_kwargs({s.name: v[s.name] for s in self.gain_specs})
        if self.pdot_toggle is not None:
            gains["pdot"] = self.pdot_toggle.value
        ctrl = self.controller_cls(model, self.Ts, **gains, **self.fixed)
        base = self.model
        plant = base.replace(m=base.m * (1 + v["dm"] / 100), mu1=base.mu1 * (1 + v["dmu1"] / 100),
                             mu2=base.mu2 * (1 + v["dmu2"] / 100), alpha=base.alpha * (1 + v["dalpha"] / 100),
                             v_c=v["v_c"], T_max=v["T_max"])
        return ctrl, plant, v["step"]

    def corners(self, values=None) -> VehicleParams:
        """The band's vehicles: the 16 corners of the box around ``model``, with the sliders' true v_c and T_max."""
        v = self.values() if values is None else values
        return self.model.replace(v_c=v["v_c"], T_max=v["T_max"]).corners(self.spread)

    def noise(self, values=None):
        """``simulate``'s ``noise=`` for the slider values: ``None`` or ``noise x (1 cm, 2 cm/s)``."""
        v = self.values() if values is None else values
        k = float(v.get("noise", 0.0))
        return None if k <= 0.0 else (k * NOISE_UNIT[0], k * NOISE_UNIT[1])

    def _simulate(self, ctrl, plant, step, values):
        noise = self.noise(values)
        if noise is None:
            return simulate(ctrl, plant, reference=step, t_final=self.t_final)
        return simulate(ctrl, plant, reference=step, t_final=self.t_final, noise=noise, seed=NOISE_SEED)

    def run(self, values=None):
        ctrl, plant, step = self.build(values)
        return self._simulate(ctrl, plant, step, values)

    def run_band(self, values=None):
        """One batch ``simulate`` of the corners (arrays (16, k)) with the sliders' controller."""
        ctrl, _, step = self.build(values)
        return self._simulate(ctrl, self.corners(values), step, values)

    def refresh(self, interactive=False):
        """Re-simulate with the current values and update the figure and readout.

        ``interactive``: a value from the browser -- the y-limits only grow now, and are fitted
        to the data again once the sliders have rested for :data:`TIGHTEN_S`; the readout's
        worst-case column (the metrics of 16 runs) is also brought up to date then, and shown
        greyed meanwhile.
        """
        with _one_blas_thread():
            self._refresh(interactive)

    def _refresh(self, interactive):
        self.n_updates += 1
        t0 = time.perf_counter()
        try:
            values = self.values()
            ctrl, plant, step = self.build(values)     # once: a design (LQR, MRAC) can cost several ms
            res = self._simulate(copy.copy(ctrl), plant, step, values)
        except (ValueError, TypeError, SimulationDiverged) as exc:
            self.result, self.band_result, self.error = None, None, str(exc)
            self.readout.value = f"<span class='uuv-bad'>⚠ {html.escape(str(exc))}</span>"
            self.keyline.value = f"<span class='uuv-bad'>⚠ {html.escape(str(exc)[:160])}</span>"
            return
        t1 = time.perf_counter()
        self.result, self.error = res, None
        self.band_result, self.band_error = None, None
        if self.band_toggle.value:
            try:
                self.band_result = self._simulate(copy.copy(ctrl), self.corners(values), step, values)
            except SimulationDiverged as exc:
                self.band_error = f"a corner diverged: {exc}"
            except Exception as exc:    # noqa: BLE001 - e.g. a student's controller that takes only floats
                self.band_error = f"the band needs a controller that runs a batch of vehicles ({exc})"
        t2 = time.perf_counter()
        self.figure.update(res, band=self.band_result, tighten=not interactive)
        t3 = time.perf_counter()
        if interactive:
            self._schedule_tighten()
        # while dragging, the numbers on the first move and then at most every READOUT_DRAG_S (the browser
        # lays the page out again for each; a dozen a second cannot be read anyway); at rest they are
        # brought up to date (_tighten)
        if not interactive or t3 - self._readout_at >= READOUT_DRAG_S:
            self.readout.value = self.readout_html(band_now=not interactive)
            self._readout_at = t3 if interactive else -math.inf
        t4 = time.perf_counter()
        self.timings.append({"run": 1e3 * (t1 - t0), "band": 1e3 * (t2 - t1), "plot": 1e3 * (t3 - t2),
                             "readout": 1e3 * (t4 - t3), "total": 1e3 * (t4 - t0)})
        if self._out is not None:
            from IPython.display import display
            self._out.clear_output(wait=True)
            with self._out:
                display(self.figure.fig)

    def _schedule_tighten(self):
        try:
            loop = asyncio.get_running_loop()
        except RuntimeError:
            # no event loop (a script, the benchmark): the rest comes when the caller says so (``settle()``)
            self._tighten_handle = None
            return
        if getattr(self, "_tighten_handle", None) is not None:
            self._tighten_handle.cancel()
        self._tighten_handle = loop.call_later(TIGHTEN_S, self._tighten)

    # -- the readout
    def readout_html(self, band_now=True) -> str:
        """The readout table for the last run (and the band's worst case).

        ``band_now=False`` (while a slider is dragged): the worst-case column keeps the values of
        the last full readout, greyed, if there is one (the 16 runs' metrics are the readout's
        largest cost); the figure's band itself is always the current one.
        """
        m = self.result.metrics()
        band = None
        if self.band_result is not None:
            cached = getattr(self, "_band_cells", None)
            if band_now or cached is None or len(cached) != (7 if isinstance(self.result.controller, MRAC) else 6):
                band = self.band_result.metrics()
                cells = [_band_end(band), _worst(band, "rise_time", "s", "max"),
                         _worst(band, "overshoot", "%", "max", nd=1), _worst_offset(band),
                         _worst(band, "peak_thrust", "N", "max", nd=1), _worst(band, "saturated_time", "s", "max")]
                if isinstance(self.result.controller, MRAC):
                    cells.append(_step_ratio_text(self.band_result))
                self._band_cells, self._band_n, stale = cells, len(band.settled), False
            else:
                cells, stale = cached, True
        rows = [("end", _end_state(m)), ("rise (10–90 %)", _fmt(m.rise_time, "s")), ("overshoot", _overshoot(m)),
                ("final error", _final_error(m)), ("peak |T|", _fmt(m.peak_thrust, "N", 1)),
                ("at T_max", _fmt(m.saturated_time, "s"))]
        if isinstance(self.result.controller, MRAC):
            # the sampled adaptive loop (chapter 7, ERRATA E18): stable while a < about 1, no sample-to-sample
            # oscillation while a <= about 1/4 (the exact loop: 0.93 and 0.229); a grows with Gamma and with |Phi| (speed, saturation)
            rows.append(("adaptive step a", _step_ratio_text(self.result)))
        with_band = self.band_result is not None
        head = "<th></th><th>this vehicle</th>"
        if with_band:
            head += f"<th>worst of {self._band_n} corners</th>"
        td = "<td class='uuv-stale'>" if with_band and stale else "<td>"
        body = "".join(f"<tr><th>{html.escape(k)}</th><td>{a}</td>" + (f"{td}{b}</td>" if with_band else "")
                       + "</tr>" for (k, a), b in zip(rows, cells if with_band else [""] * len(rows)))
        note = ""
        if self.band_error:
            note = f"<div class='uuv-note uuv-bad'>band off: {html.escape(self.band_error[:300])}</div>"
        elif with_band:
            note = ("<div class='uuv-note'>shaded: min–max of the corners of the "
                    f"±{100 * self.spread:g} % box around the belief; line: this vehicle"
                    + (" (worst case: when the slider rests)" if stale else "") + "</div>")
        self.keyline.value = self.keyline_html(m, cells[0] if with_band else None)
        return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>{note}"

    def keyline_html(self, m=None, band_end=None) -> str:
        """The key figures in one line (shown under the figure when it sits above the sliders)."""
        m = self.result.metrics() if m is None else m
        parts = [_end_state(m), f"overshoot {_overshoot(m)}", f"peak |T| {_fmt(m.peak_thrust, 'N', 1)}"]
        if band_end:
            parts.append(f"corners: {band_end}")
        return " · ".join(parts)

    def _on_change(self, change):
        """A slider moved.  Set from code: re-simulate now.  Moved in the browser: re-simulate once the
        kernel has read the messages already waiting, with the latest values (a drag sends a value
        per mouse move; handling each in turn would make the figure trail the hand)."""
        self.n_changes += 1
        owner = change.get("owner") if isinstance(change, dict) else getattr(change, "owner", None)
        if getattr(owner, "_property_lock", None):      # the change comes from the front end
            if self._pending:
                return
            try:
                loop = asyncio.get_running_loop()
            except RuntimeError:
                loop = None
            if loop is not None:
                self._pending = True
                # a few ms: the messages already waiting are read first, and only the last value is simulated
                loop.call_later(COALESCE_S, self._flush)
                return
            self.refresh(interactive=True)      # no event loop (the benchmark): handled at once, as a drag
            return
        self.refresh()

    def _flush(self):
        self._pending = False
        self.refresh(interactive=True)

    def settle(self):
        """What a pause in the dragging does: fit the y-limits, complete the readout (also from code)."""
        if getattr(self, "_tighten_handle", None) is not None:
            self._tighten_handle.cancel()
        self._tighten()

    def _tighten(self):
        """The sliders rest: y-limits fitted to the data, the readout's worst case brought up to date."""
        self._tighten_handle = None
        if self.result is None:
            return
        t0 = time.perf_counter()
        with _one_blas_thread():
            self.figure.tighten()
            self.readout.value = self.readout_html(band_now=True)
            self._readout_at = -math.inf
        self.rest_timings.append(1e3 * (time.perf_counter() - t0))

    def _ipython_display_(self):
        from IPython.display import display
        display(self.widget)


# -- readout cells (no negative zeros, "—" for undefined, "not settled" when it did not)
def _num(x, spec):
    from .metrics import _num as num
    return num(x, spec)


def _fmt(x, unit, nd=2):
    x = float(x)
    if not np.isfinite(x):
        return "—"
    return f"{_num(x, f'.{nd}f')} {unit}"


def _step_ratio_text(res):
    """``max a`` of an MRAC run (:func:`uuvlib.mrac_analysis.run_step_ratio`) and what it means."""
    from .mrac_analysis import STEP_LIMIT, run_step_ratio

    a = float(np.nanmax(run_step_ratio(res)))
    if not np.isfinite(a):
        return "—"
    if a >= STEP_LIMIT:
        return f"<span class='uuv-bad'>{a:.2f} ≥ 1: Γ past the sampled-data limit, Θ̂ jumps</span>"
    if a > 0.25:
        return f"{a:.2f} (&lt; ≈1 stable; &gt; ≈1/4: Θ̂ oscillates sample to sample)"
    return f"{a:.3f} (&lt; ≈1/4)"


def _end_state(m):
    if m.state == "settled":
        return f"settled in {_fmt(m.settling_time, 's')}"
    if m.state == "offset":
        return "<span class='uuv-bad'>not settled: offset</span>"
    if m.state == "limit cycle":
        return f"<span class='uuv-bad'>limit cycle (p-p {m.peak_to_peak:.3g} m)</span>"
    return f"<span class='uuv-bad'>not settled (p-p {m.peak_to_peak:.3g} m)</span>"


def _overshoot(m):
    if m.state == "offset":
        return f"{_fmt(m.overshoot, '%', 1)} past its offset"
    return _fmt(m.overshoot, "%", 1) if np.isfinite(m.overshoot) else "— (not settled)"


def _final_error(m):
    if m.state in ("settled", "offset"):
        e = _fmt(m.steady_state_error, "m", 3)
        return e if m.state == "settled" else f"<span class='uuv-bad'>offset {e}</span>"
    return "— (still moving)"


def _band_end(b):
    if b is None:
        return ""
    n = len(b.settled)
    counts = {s: int(np.sum(b.state == s)) for s in ("settled", "offset", "limit cycle", "moving")}
    parts = [f"{counts['settled']}/{n} settled"]
    if counts["settled"]:
        parts[0] += f" (by {_fmt(np.max(b.settling_time[b.settled]), 's')})"
    if counts["offset"]:
        parts.append(f"{counts['offset']} offset")
    if counts["limit cycle"]:
        parts.append(f"{counts['limit cycle']} limit cycle (p-p ≤ {np.max(b.peak_to_peak[b.state == 'limit cycle']):.3g} m)")
    if counts["moving"]:
        parts.append(f"{counts['moving']} still moving")
    text = "; ".join(parts)
    return text if counts["settled"] == n else f"<span class='uuv-bad'>{text}</span>"


def _worst(b, field, unit, how, nd=2):
    if b is None:
        return ""
    x = np.asarray(getattr(b, field), dtype=float)
    x = x[np.isfinite(x)]
    if field == "overshoot" and x.size < len(b.settled):
        missing = len(b.settled) - x.size
        return (_fmt(np.max(x), unit, nd) + f" ({missing} not settled)") if x.size else "— (none settled)"
    return _fmt(np.max(x), unit, nd) if x.size else "—"


def _worst_offset(b):
    if b is None:
        return ""
    e = np.asarray(b.steady_state_error, dtype=float)
    fin = np.isfinite(e)
    if not fin.any():
        return "— (none at rest)"
    worst = e[fin][np.argmax(np.abs(e[fin]))]
    text = f"|e| ≤ {_num(abs(worst), '.3f')} m"
    return text + (f" ({int((~fin).sum())} moving)" if (~fin).any() else "")


__all__ = ["Slider", "SPECS", "PLANT_SLIDERS", "DEFAULT_PANELS", "StepExplorer", "make_slider"]
