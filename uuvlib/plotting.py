"""Plotting helpers: pure functions of a :class:`~uuvlib.SimResult`.

``StepFigure`` keeps one figure and its lines, so a widget can re-plot by
``line.set_data`` instead of drawing a new figure on every slider event.
"""

from __future__ import annotations

import numpy as np

#: y-axis labels of the panels a StepFigure can show.
PANELS = {
    "p": "position p [m]",
    "v": "velocity v [m/s]",
    "thrust": "thrust T [N]",
    "integrator": "integrator ∫e dt [m s]",
    "zeta": "ζ and v [m/s]",
    "s": "sliding variable s [m/s]",
    "nu": "ν [m/s²]",
    "x_ref": "x_ref and x",
    "theta_hat": "Θ̂",
    "u_ad": "u_ad [N]",
    "e": "e = p − r [m]",
}


def _signal(result, name):
    if name == "p":
        return result.p
    if name == "v":
        return result.v
    if name == "thrust":
        return result.thrust
    if name == "e":
        return result.e
    return result.signals[name]


class StepFigure:
    """A persistent figure: one panel per signal, updated in place.

    Parameters
    ----------
    panels : sequence of str
        Keys of :data:`PANELS` (``"p"``, ``"v"``, ``"thrust"`` and the
        controller's internal signals such as ``"integrator"`` or ``"s"``).
    figsize : (float, float)
    fig : matplotlib Figure, optional
        Draw into this figure (else ``matplotlib.pyplot.figure``).

    Examples
    --------
    >>> sf = StepFigure(("p", "v", "thrust"))
    >>> sf.update(result)            # set_data on every line, then draw_idle
    """

    def __init__(self, panels=("p", "v", "thrust"), figsize=(8.0, 6.0), fig=None, title=None):
        import matplotlib.pyplot as plt

        unknown = [p for p in panels if p not in PANELS]
        if unknown:
            raise ValueError(f"panels must be among {sorted(PANELS)}; got {unknown}")
        self.panels = tuple(panels)
        if fig is None:
            with plt.ioff():
                fig = plt.figure(figsize=figsize)
        self.fig = fig
        self.axes = {}
        self.lines = {}
        self.guides = {}
        gs = fig.add_gridspec(len(self.panels), 1, hspace=0.12)
        first = None
        for i, name in enumerate(self.panels):
            ax = fig.add_subplot(gs[i, 0], sharex=first)
            first = first or ax
            ax.set_ylabel(PANELS[name], fontsize=8)
            ax.grid(True, alpha=0.3)
            if i < len(self.panels) - 1:
                ax.tick_params(labelbottom=False)
            self.axes[name] = ax
            self.lines[name] = []
            self.guides[name] = []
        self.axes[self.panels[-1]].set_xlabel("t [s]")
        self._background = None
        self._draw_cid = None
        self.n_blits = 0
        if title:
            fig.suptitle(title, fontsize=10)
        self.result = None

    def _ensure_lines(self, name, count, labels):
        ax = self.axes[name]
        while len(self.lines[name]) < count:
            (ln,) = ax.plot([], [], lw=1.4)
            self.lines[name].append(ln)
        for ln, lab in zip(self.lines[name], labels):
            ln.set_label(lab)

    def _guide(self, name, k, y, t, style="--", color="0.4"):
        ax = self.axes[name]
        while len(self.guides[name]) <= k:
            (ln,) = ax.plot([], [], style, color=color, lw=0.9)
            self.guides[name].append(ln)
        y = np.asarray(y, dtype=float)
        if y.ndim == 0 or np.all(y == y.flat[0]):
            # a constant guide (a bound, a step reference) is two points, not one per sample
            t, y = np.array([t[0], t[-1]]), np.full(2, y.flat[0])
        self.guides[name][k].set_data(t, y)

    def update(self, result, draw=True):
        """Show ``result`` (a single-vehicle SimResult) by ``set_data``; rescale; redraw."""
        if result.p.ndim != 1:
            raise ValueError("StepFigure.update shows one vehicle; for a batch use plot_envelope")
        t = result.t
        ctrl = result.controller
        limits_changed = False
        for name in self.panels:
            y = np.asarray(_signal(result, name))
            if name == "x_ref":
                # reference-model states against the measured x = (x_I, p, v)
                x = np.stack([result.signals["integrator"], result.p, result.v], axis=-1)
                ys = [y[:, 0], y[:, 1], y[:, 2], x[:, 1]]
                labels = ["x_I,ref", "p_ref", "v_ref", "p"]
            elif y.ndim == 2:
                ys = [y[:, i] for i in range(y.shape[1])]
                labels = [f"{name}[{i}]" for i in range(y.shape[1])]
            else:
                ys, labels = [y], [name]
            if name == "zeta":
                ys.append(result.v)
                labels = ["ζ", "v"]
            self._ensure_lines(name, len(ys), labels)
            for ln, yy in zip(self.lines[name], ys):
                ln.set_data(t, yy)
            if name == "p":
                self._guide(name, 0, result.r, t, style="--", color="k")
            elif name == "thrust":
                self._guide(name, 0, result.plant.T_max, t, style=":")
                self._guide(name, 1, -result.plant.T_max, t, style=":")
            elif name == "s" and hasattr(ctrl, "eps"):
                self._guide(name, 0, ctrl.eps, t, style=":")
                self._guide(name, 1, -ctrl.eps, t, style=":")
            elif name == "theta_hat" and hasattr(ctrl, "theta_max"):
                for i, b in enumerate(ctrl.theta_max):
                    color = self.lines[name][i].get_color()
                    self._guide(name, 2 * i, b, t, style=":", color=color)
                    self._guide(name, 2 * i + 1, -b, t, style=":", color=color)
            ax = self.axes[name]
            if len(ys) > 1 and ax.get_legend() is None:
                ax.legend(fontsize=7, loc="upper right")
            limits_changed |= self._sticky_ylim(ax, self.lines[name] + self.guides[name])
        ax0 = self.axes[self.panels[0]]
        if tuple(ax0.get_xlim()) != (t[0], t[-1]):
            ax0.set_xlim(t[0], t[-1])
            limits_changed = True
        self.result = result
        if draw:
            self.redraw(full=limits_changed)
        return self

    # -- drawing: a full draw when the axes change, else blit the lines onto the saved background
    def _sticky_ylim(self, ax, artists):
        """Keep the y-limits while the data fit and fill at least 40 % of them; else rescale (5 % margin)."""
        lo, hi = np.inf, -np.inf
        for a in artists:
            y = np.asarray(a.get_ydata(), dtype=float)
            y = y[np.isfinite(y)]
            if y.size:
                lo, hi = min(lo, y.min()), max(hi, y.max())
        if not np.isfinite(lo):
            return False
        span = hi - lo
        if span < 1e-12:
            span = max(abs(hi), 1.0) * 0.1
            lo, hi = lo - span / 2, hi + span / 2
        cur_lo, cur_hi = ax.get_ylim()
        if cur_lo <= lo and hi <= cur_hi and span >= 0.4 * (cur_hi - cur_lo):
            return False
        ax.set_ylim(lo - 0.05 * span, hi + 0.05 * span)
        return True

    def _animated(self):
        return [a for name in self.panels for a in self.lines[name] + self.guides[name]]

    def _on_draw(self, event):
        # a full draw (ours, a resize, the browser asking) paints everything but the lines:
        # keep that as the background, then paint the lines on top
        canvas = self.fig.canvas
        self._background = canvas.copy_from_bbox(self.fig.bbox)
        for a in self._animated():
            self.fig.draw_artist(a)

    def redraw(self, full=False):
        """Show the current line data: blit when only the lines changed, else a full (idle) draw."""
        canvas = self.fig.canvas
        if not hasattr(canvas, "copy_from_bbox"):
            canvas.draw_idle()
            return
        if self._draw_cid is None:
            self._draw_cid = canvas.mpl_connect("draw_event", self._on_draw)
            full = True
        for a in self._animated():          # including lines created since the last call
            a.set_animated(True)
        if full or self._background is None:
            self._background = None
            canvas.draw_idle()
            return
        canvas.restore_region(self._background)
        for a in self._animated():
            self.fig.draw_artist(a)
        canvas.blit(self.fig.bbox)
        self.n_blits += 1


def plot_step(result, panels=("p", "v", "thrust"), **kwargs) -> StepFigure:
    """Plot one run on a new :class:`StepFigure` and return it."""
    return StepFigure(panels, **kwargs).update(result)


def plot_envelope(ax, t, Y, color=None, label=None, quantiles=(0.05, 0.95)):
    """Median line and a shaded band between ``quantiles`` of a batch ``Y`` (n, k)."""
    Y = np.asarray(Y)
    lo, med, hi = np.quantile(Y, [quantiles[0], 0.5, quantiles[1]], axis=0)
    (ln,) = ax.plot(t, med, color=color, label=label, lw=1.4)
    ax.fill_between(t, lo, hi, color=ln.get_color(), alpha=0.2, lw=0)
    ax.plot(t, Y.min(axis=0), color=ln.get_color(), lw=0.5, alpha=0.6)
    ax.plot(t, Y.max(axis=0), color=ln.get_color(), lw=0.5, alpha=0.6)
    return ln


def compare_figure(results: dict, figsize=(9.0, 6.5)):
    """Position, velocity and thrust of several single runs ``{label: SimResult}``, one figure."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 1, sharex=True, figsize=figsize)
    for label, res in results.items():
        axes[0].plot(res.t, res.p, label=label, lw=1.3)
        axes[1].plot(res.t, res.v, lw=1.3)
        axes[2].plot(res.t, res.thrust, lw=1.3)
    first = next(iter(results.values()))
    axes[0].plot(first.t, first.r, "k--", lw=0.9, label="r")
    for ax, lab in zip(axes, ("p [m]", "v [m/s]", "T [N]")):
        ax.set_ylabel(lab)
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("t [s]")
    axes[0].legend(fontsize=7, ncol=3)
    fig.tight_layout()
    return fig
