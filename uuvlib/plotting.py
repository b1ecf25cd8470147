"""Plotting helpers: pure functions of a :class:`~uuvlib.SimResult`.

``StepFigure`` keeps one figure and its lines, so a widget can re-plot by
``line.set_data`` instead of drawing a new figure on every slider event.  It
can also draw, behind each line, the envelope of a batch of runs (the 16
corners of the uncertainty box) with the same colour.

Every update is one ordinary full draw (``draw_idle``); nothing is blitted or
marked animated.  Under ipympl, every frame sent to the browser is a full
image (never a difference against a frame the browser may have dropped), so
what the browser shows is the kernel's figure.  The figures save to any
format matplotlib writes (PNG, PDF, SVG, EPS).
"""

from __future__ import annotations

import os

import numpy as np

#: y-axis labels (with units) of the panels a StepFigure can show.
PANELS = {
    "p": "p [m]",
    "v": "v [m/s]",
    "thrust": "T [N]",
    "integrator": r"$x_I$ [m·s]",
    "zeta": "ζ, v [m/s]",
    "s": "s [m/s]",
    "nu": "ν [m/s²]",
    "x_ref": r"$p_\mathrm{ref}$, p [m]",
    "v_ref": r"$v_\mathrm{ref}$, v [m/s]",
    "x_I_ref": r"$x_{I,\mathrm{ref}}$, $x_I$ [m·s]",
    "theta_hat": "$\\hat\\Theta_u$ [–], $\\hat\\Theta_{1,2}$\n[N s²/m², N s⁴/m⁴]",
    "u_ad": "u_ad [N]",
    "e": "e = p − r [m]",
}

#: What each panel shows, in words (the panel's title when it has one line).
TITLES = {
    "p": "position",
    "v": "velocity (water-relative)",
    "thrust": "thrust (±T_max dotted)",
    "integrator": r"$x_I = \int e\,dt$ + anti-windup",
    "zeta": "virtual control ζ, velocity",
    "s": "s, |s| ≤ ε shaded (symlog)",
    "nu": "linear control ν",
    "x_ref": "reference model, vehicle",
    "v_ref": "reference model, vehicle",
    "x_I_ref": "reference model, vehicle",
    "theta_hat": "estimates",
    "u_ad": "adaptive thrust u_ad",
    "e": "tracking error",
}

#: Legend names of the components of vector signals (the chapter's symbols).
THETA_NAMES = (r"$\hat\Theta_u$", r"$\hat\Theta_1$", r"$\hat\Theta_2$")

FONT = 10.0   # pt: the smallest text in a figure (readable on a projector)



def _series(result, name):
    """``[(legend name, y)]`` of one panel; ``y`` has time last: (k,) or (n, k) for a batch."""
    sig = result.signals
    if name == "p":
        return [("p", result.p)]
    if name == "v":
        return [("v", result.v)]
    if name == "thrust":
        return [("T", result.thrust)]
    if name == "e":
        return [("e", result.e)]
    if name == "zeta":
        return [("ζ", sig["zeta"]), ("v", result.v)]
    if name in ("x_ref", "v_ref", "x_I_ref"):
        # the reference-model state x_ref = (x_I, p, v)_ref against the vehicle's own
        i, ref, own_name, own = {"x_ref": (1, r"$p_\mathrm{ref}$", "p", result.p),
                                 "v_ref": (2, r"$v_\mathrm{ref}$", "v", result.v),
                                 "x_I_ref": (0, r"$x_{I,\mathrm{ref}}$", r"$x_I$", sig.get("integrator"))}[name]
        out = [(ref, np.asarray(sig["x_ref"])[..., i])]
        return out if own is None else out + [(own_name, own)]
    if name == "integrator":
        return [(r"$x_I$", sig["integrator"])]
    y = np.asarray(sig[name])
    if name == "theta_hat":
        return [(THETA_NAMES[i], y[..., i]) for i in range(y.shape[-1])]
    comps = y.shape[-1] if y.ndim == (3 if result.p.ndim == 2 else 2) else 0
    if comps:
        return [(f"{name}[{i}]", y[..., i]) for i in range(comps)]
    return [(name, y)]


_REF_PANELS = ("x_ref", "v_ref", "x_I_ref")


def _data_range(arrays):
    """(lo, hi) of the finite values of ``arrays`` (a span of at least 10 % of the value, or of 1, around a
    constant), or None if there are none: what the y-limits must hold."""
    lo, hi = np.inf, -np.inf
    for y in arrays:
        y = np.asarray(y, dtype=float).ravel()
        a, b = y.min(initial=np.inf), y.max(initial=-np.inf)
        if not (np.isfinite(a) and np.isfinite(b)):     # a NaN or an inf: the finite values only
            y = y[np.isfinite(y)]
            if not y.size:
                continue
            a, b = y.min(), y.max()
        lo, hi = min(lo, a), max(hi, b)
    if not np.isfinite(lo):
        return None
    if hi - lo < 1e-12:
        span = max(abs(hi), 1.0) * 0.1
        lo, hi = lo - span / 2, hi + span / 2
    return lo, hi


def _eps_locator(eps):
    """Ticks of a symlog axis linear inside +-eps: 0, +-eps, and the decades at least 10 eps out."""
    from matplotlib.ticker import Locator

    class EpsLocator(Locator):
        def __call__(self):
            lo, hi = sorted(self.axis.get_view_interval())
            ticks = [0.0, eps, -eps]
            k = np.ceil(np.log10(10 * eps))
            while 10 ** k <= max(abs(lo), abs(hi)):
                ticks += [10 ** k, -10 ** k]
                k += 1
            return sorted(x for x in ticks if lo <= x <= hi)

    return EpsLocator()


def _eps_formatter():
    from matplotlib.ticker import FuncFormatter

    return FuncFormatter(lambda x, pos: _num_text(x))


def _num_text(x):
    """Two significant digits, a real minus sign and no negative zero."""
    s = f"{x:.2g}"
    if s.lstrip("-") in ("0", "0.0"):
        s = "0"
    return s.replace("-", "−")


def _check_panels(panels):
    if isinstance(panels, str) or not hasattr(panels, "__iter__"):
        raise ValueError(f"panels must be a sequence of panel names among {sorted(PANELS)}; got {panels!r}")
    panels = tuple(panels)
    odd = [p for p in panels if not isinstance(p, str)]
    if odd:
        raise TypeError(f"panels must be a flat sequence of panel names (strings) among {sorted(PANELS)}, one per "
                        f"panel, e.g. panels=('p', 'v'); got {odd[0]!r:.60} in {panels!r:.120}")
    unknown = [p for p in panels if p not in PANELS]
    if unknown or not panels:
        raise ValueError(f"panels must be a non-empty sequence of names among {sorted(PANELS)}; "
                         f"got unknown {unknown}" if unknown else "panels must not be empty")
    return panels


def _grid(fig, n, margins):
    """Axes positions: 1-2 panels stacked; 3: the first across the top, two below; 4+: two columns.

    ``margins`` (fixed, in figure fractions, computed once from the figure size): no layout engine
    runs on each draw (constrained layout would triple the cost of a frame).
    """
    kw = margins(n)
    if n <= 2:
        gs = fig.add_gridspec(n, 1, **kw)
        return [gs[i, 0] for i in range(n)]
    if n == 3:
        gs = fig.add_gridspec(2, 2, **kw)
        return [gs[0, :], gs[1, 0], gs[1, 1]]
    rows = (n + 1) // 2
    gs = fig.add_gridspec(rows, 2, **kw)
    return [gs[i // 2, i % 2] for i in range(n)]


class StepFigure:
    """A persistent figure: one panel per signal, updated in place.

    Parameters
    ----------
    panels : sequence of str
        Keys of :data:`PANELS` (``"p"``, ``"v"``, ``"thrust"`` and the
        controller's internal signals such as ``"integrator"`` or ``"s"``).
    figsize : (float, float), inches
    fig : matplotlib Figure, optional
        Draw into this figure (else a new one, constrained layout, not shown by pyplot).
    title : str, optional

    Examples
    --------
    >>> sf = StepFigure(("p", "v", "thrust"))
    >>> sf.update(result)                  # set_data on every line, then draw_idle
    >>> sf.update(result, band=corners)    # and the envelope of a batch run behind each line
    >>> sf.fig.savefig("step.pdf")
    """

    def __init__(self, panels=("p", "v", "thrust"), figsize=(8.0, 6.0), fig=None, title=None):
        import matplotlib.pyplot as plt

        self.panels = _check_panels(panels)
        own = fig is None
        if own:
            with plt.ioff():
                fig = plt.figure(figsize=figsize)
        self.fig = fig
        self.axes = {}
        self.lines = {}
        self.guides = {}      # reference lines that count for the y-scale (r, Theta*)
        self.bounds = {}      # limits drawn dotted that do not set the y-scale (T_max, eps, Theta_max)
        self.bands = {}       # the envelope of a batch behind each line
        self.titles = {}
        first = None
        w_px, h_px = fig.get_size_inches() * 72.0      # in points: the fonts are in points
        top_pt = 2.4 * FONT + (1.6 * FONT if title else 0.0)

        def margins(n):
            rows = n if n <= 2 else (n + 1) // 2
            # room for 6-character tick labels and the y-label at the left of each column,
            # for a title line above each row and the tick labels + t-label at the bottom
            lines = max(PANELS[p].count("\n") for p in self.panels) if n > 2 else 0
            # a two-line y-label (the units of Theta_hat's components) gets one more line of room
            left, bottom, gap_h = (5.4 + 1.3 * lines) * FONT, 3.4 * FONT, 3.2 * FONT
            cols = 1 if n <= 2 else 2
            right = 1.6 * FONT
            ax_w = (w_px - left - right - (cols - 1) * left) / cols
            ax_h = (h_px - top_pt - bottom - (rows - 1) * gap_h) / rows
            return dict(left=left / w_px, right=1 - right / w_px, bottom=bottom / h_px, top=1 - top_pt / h_px,
                        wspace=left / max(ax_w, 1.0), hspace=gap_h / max(ax_h, 1.0))

        specs = _grid(fig, len(self.panels), margins) if own else \
            [fig.add_gridspec(len(self.panels), 1)[i, 0] for i in range(len(self.panels))]
        for name, spec in zip(self.panels, specs):
            ax = fig.add_subplot(spec, sharex=first)
            first = first or ax
            ax.set_ylabel(PANELS[name], fontsize=FONT, labelpad=2)
            ax.tick_params(labelsize=FONT, pad=2)
            ax.locator_params(axis="y", nbins=5)
            ax.grid(True, alpha=0.3)
            ax.set_axisbelow(True)
            ax.set_autoscale_on(False)     # the limits are ours (_sticky_ylim): never changed behind our back
            for sp in ax.spines.values():   # below the data: a frame painted on the background equals a full draw
                sp.set_zorder(0.6)
            # a plain text, not ax.set_title: a title re-measures the axes on every draw
            self.titles[name] = ax.text(0.0, 1.0 + 0.25 * FONT / 72.0 / max(ax.get_position().height *
                                                                                  fig.get_size_inches()[1], 0.1),
                                        TITLES[name], transform=ax.transAxes, fontsize=FONT, ha="left",
                                        va="bottom")
            self.axes[name] = ax
            self.lines[name] = []
            self.guides[name] = []
            self.bounds[name] = []
            self.bands[name] = []
        # the time label on the bottom panel of each column
        cols = 1 if len(self.panels) <= 2 or not own else 2
        for name in self.panels[-cols:]:
            self.axes[name].set_xlabel("t [s]", fontsize=FONT, labelpad=1)
        for name in self.panels[:-cols]:
            self.axes[name].tick_params(labelbottom=False)
        if title:
            fig.suptitle(title, fontsize=FONT + 1, y=1 - 0.3 * FONT / h_px)
        self.result = None
        self.band = None
        self.n_draws = 0
        self.n_blits = 0      # kept for old callers: there are no partial frames any more
        self._background = None
        self._bg_cache = {}      # state -> (background, extents): the last BACKGROUNDS_KEPT rendered
        self._bg_state_now = None    # (key, limits...) of the background in use (see _bg_state)
        self.n_restored = 0      # backgrounds taken from that cache instead of rendered
        self._scale = {}
        self.n_partial = 0       # of those, renders of only the axes whose limits changed
        self.n_backgrounds = 0   # full renders of the axes, ticks and labels (the rest paints the data only)
        if own:
            # we draw this figure ourselves (redraw): no pyplot auto-draw on every set_data, which under
            # ipympl would make the browser ask for a second, full draw of each update
            fig.stale_callback = None
        fig.canvas.mpl_connect("draw_event", _force_full_frames)

    # -- artists
    def _ensure_lines(self, name, labels):
        ax = self.axes[name]
        while len(self.lines[name]) < len(labels):
            (ln,) = ax.plot([], [], lw=1.6)
            if name in _REF_PANELS and not self.lines[name]:
                # the reference model's state: dashed, on top of the vehicle's line (else p hides p_ref)
                ln.set(lw=1.9, dashes=(3.0, 2.0), zorder=2.5)
            self.lines[name].append(ln)
        for ln, lab in zip(self.lines[name], labels):
            ln.set_label(lab)

    @staticmethod
    def _const(t, y):
        # a constant line (a bound, a step reference) is two points, not one per sample
        y = np.asarray(y, dtype=float)
        if y.ndim == 0 or np.all(y == y.flat[0]):
            return np.array([t[0], t[-1]]), np.full(2, y.flat[0])
        return t, y

    def _line(self, store, name, k, t, y, style, color, label=None):
        ax = self.axes[name]
        while len(store[name]) <= k:
            (ln,) = ax.plot([], [], style, color=color, lw=1.0)
            store[name].append(ln)
        ln = store[name][k]
        ln.set_data(*self._const(t, y))
        ln.set_color(color)
        if label:
            ln.set_label(label)

    def update(self, result, draw=True, band=None, tighten=True):
        """Show ``result`` (a single-vehicle SimResult) by ``set_data``; rescale; redraw.

        ``band``: a batch SimResult of the same controller (e.g. the 16 corners); its
        min-max envelope is drawn behind each line, in the line's colour.  ``None``
        removes the envelope.  ``tighten=False``: the y-limits only grow (while a slider is
        dragged: a rescale is a full redraw); :meth:`tighten` later fits them to the data again.
        """
        if result.p.ndim != 1:
            raise ValueError("StepFigure.update shows one vehicle; for a batch use plot_envelope "
                             "or pass it as band=")
        if band is not None and band.p.ndim != 2:
            raise ValueError("band must be a batch SimResult (arrays of shape (n, k))")
        t = result.t
        ctrl = result.controller
        before = {name: self.axes[name].get_ylim() for name in self.panels}
        rescaled = False        # every axes: re-render the whole background
        changed = set()         # these axes' limits or scale changed: re-render them only
        for name in self.panels:
            ax = self.axes[name]
            series = _series(result, name)
            self._ensure_lines(name, [lab for lab, _ in series])
            for ln, (_, y) in zip(self.lines[name], series):
                ln.set_data(t, y)
            for ln in self.lines[name][len(series):]:
                ln.set_data([], [])
            scale = [y for _, y in series]
            # the band: min-max of the batch behind each line, one polygon per line, updated in place
            envelopes = []
            if band is not None:
                for _, Y in _series(band, name)[:len(series)]:
                    Y = np.asarray(Y, dtype=float)
                    lo, hi = Y.min(axis=0), Y.max(axis=0)
                    if np.isnan(lo).any() or np.isnan(hi).any():      # (nanmin is several times slower)
                        lo, hi = np.nanmin(Y, axis=0), np.nanmax(Y, axis=0)
                    envelopes.append((lo, hi))
            while len(self.bands[name]) > len(envelopes):
                self.bands[name].pop().remove()
            for k, (lo, hi) in enumerate(envelopes):
                xy = np.concatenate([np.column_stack([band.t, lo]), np.column_stack([band.t[::-1], hi[::-1]])])
                if k < len(self.bands[name]):
                    self.bands[name][k].set_xy(xy)
                else:
                    from matplotlib.patches import Polygon
                    poly = Polygon(xy, closed=True, facecolor=self.lines[name][k].get_color(), alpha=0.2, lw=0,
                                   zorder=1)
                    ax.add_patch(poly)
                    self.bands[name].append(poly)
                scale += [lo, hi]
            if name == "p":
                self._line(self.guides, name, 0, t, result.r, "--", "k", "r")
                scale.append(result.r)
            elif name == "thrust":
                for k, sign in enumerate((1.0, -1.0)):
                    self._line(self.bounds, name, k, t, sign * result.plant.T_max, ":", "0.35")
            elif name == "s" and hasattr(ctrl, "eps"):
                eps = float(ctrl.eps)
                for k, sign in enumerate((1.0, -1.0)):
                    self._line(self.bounds, name, k, t, sign * eps, ":", "0.35")
                # the boundary layer |s| <= eps, shaded, on a symlog axis linear inside +-eps: a 0.05 m/s
                # layer is as tall as a decade of |s| (on a linear -3..0 axis it was one pixel)
                span = np.array([[t[0], -eps], [t[-1], -eps], [t[-1], eps], [t[0], eps]])
                if len(self.bounds[name]) < 3:
                    from matplotlib.patches import Polygon
                    poly = Polygon(span, closed=True, facecolor="0.5", alpha=0.18, lw=0, zorder=0.9)
                    ax.add_patch(poly)
                    self.bounds[name].append(poly)
                else:
                    self.bounds[name][2].set_xy(span)
                if ax.get_yscale() != "symlog" or getattr(ax, "_uuv_linthresh", None) != eps:
                    ax.set_yscale("symlog", linthresh=eps, linscale=1.0)
                    from matplotlib.ticker import NullLocator

                    ax.yaxis.set_major_locator(_eps_locator(eps))
                    ax.yaxis.set_major_formatter(_eps_formatter())
                    ax.yaxis.set_minor_locator(NullLocator())
                    ax._uuv_linthresh = eps
                    changed.add(name)
                scale.append(np.array([-eps, eps]))
            elif name == "theta_hat" and hasattr(ctrl, "ideal_theta"):
                star = np.asarray(ctrl.ideal_theta(result.plant), dtype=float)
                for i, ln in enumerate(self.lines[name]):
                    self._line(self.guides, name, i, t, star[i], "--", ln.get_color())
                    if hasattr(ctrl, "theta_max"):
                        b = float(np.asarray(ctrl.theta_max)[i])
                        self._line(self.bounds, name, 2 * i, t, b, ":", ln.get_color())
                        self._line(self.bounds, name, 2 * i + 1, t, -b, ":", ln.get_color())
            if (len(self.lines[name]) > 1 or name == "p") and ax.get_legend() is None:
                # in the title row, outside the data: part of the background, never over a curve
                handles = list(self.lines[name]) + (self.guides[name][:1] if name == "p" else [])
                if name == "theta_hat" and self.guides[name]:
                    from matplotlib.lines import Line2D
                    handles.append(Line2D([], [], ls="--", color="0.3", lw=1.0, label="Θ*"))
                ax.legend(handles=handles, fontsize=FONT, loc="lower right", bbox_to_anchor=(1.0, 1.0),
                          ncol=len(handles), frameon=False, borderaxespad=0.0, borderpad=0.1,
                          handlelength=1.1, handletextpad=0.3, columnspacing=0.6)
                self.titles[name].set_text("" if name != "p" else TITLES[name])
            self._scale[name] = scale
            if self._sticky_ylim(ax, scale, shrink=tighten):
                changed.add(name)
        ax0 = self.axes[self.panels[0]]
        if tuple(ax0.get_xlim()) != (t[0], t[-1]):
            ax0.set_xlim(t[0], t[-1])
            rescaled = True
        self.result, self.band = result, band
        if changed and not rescaled:
            self._reuse_kept_limits(before, shrink=tighten)
        if draw:
            self.redraw(full=rescaled, axes=changed)
        return self

    def _reuse_kept_limits(self, before, shrink):
        """New y-limits are needed: if a kept background's limits (:data:`BACKGROUNDS_KEPT`) would do for every
        panel -- the data inside them (and filling 30 % of them at rest; while dragging, the limits before this
        update inside them too: they only grow), everything else the same -- take those, so that its background
        is restored instead of rendered.  Clicks that alternate between two values then render nothing after
        the first round trip, even when a rest in between fitted the limits to the other value."""
        if not self._bg_cache:
            return False
        canvas = self.fig.canvas
        now = self._bg_state((canvas.get_width_height(physical=True), self._titles_key()))
        names = {self.axes[n]: n for n in self.panels}
        ranges = {ax: _data_range(self._scale.get(n, ())) for ax, n in names.items()}
        for state in reversed(list(self._bg_cache)):       # the newest first
            if state[0] != now[0] or len(state[1]) != len(now[1]):
                continue
            ok = True
            for ax, cand, cur in zip(self.fig.axes, state[1], now[1]):
                if cand[0] != cur[0] or cand[2:] != cur[2:]:
                    ok = False
                    break
                name, rng = names.get(ax), ranges.get(ax)
                (c_lo, c_hi) = cand[1]
                if rng is None:
                    ok = cand[1] == cur[1]
                else:
                    lo, hi = rng
                    ok = c_lo <= lo and hi <= c_hi and (hi - lo >= 0.3 * (c_hi - c_lo) if shrink else
                                                        c_lo <= before[name][0] and before[name][1] <= c_hi)
                if not ok:
                    break
            if ok:
                for ax, cand in zip(self.fig.axes, state[1]):
                    ax.set_ylim(*cand[1])
                return True
        return False

    def tighten(self, draw=True):
        """Fit y-limits that the data fill less than 30 % of (after updates with ``tighten=False``).

        Returns True if any limits changed (and then redraws)."""
        before = {name: self.axes[name].get_ylim() for name in self.panels}
        changed = {name for name in self.panels
                   if name in self._scale and self._sticky_ylim(self.axes[name], self._scale[name], shrink=True)}
        if changed:
            self._reuse_kept_limits(before, shrink=True)
        if changed and draw:
            self.redraw(axes=changed)
        return bool(changed)

    @staticmethod
    def _sticky_ylim(ax, arrays, shrink=True):
        """Keep the y-limits while the data fit and fill at least 30 % of them; else rescale (6 % margin,
        20 % on a side where the data outgrew the old limits).

        Only the data, the envelope and the reference count: bounds such as +-T_max are drawn but do
        not set the scale (a 1 N thrust is not shown on a +-50 N axis).  Returns True if rescaled.
        """
        rng = _data_range(arrays)
        if rng is None:
            return False
        lo, hi = rng
        span = hi - lo
        cur_lo, cur_hi = ax.get_ylim()
        if shrink:
            ax._uuv_grew_in_drag = False        # fitted at rest (or set from code): a new drag starts tight
        if cur_lo <= lo and hi <= cur_hi and (span >= 0.3 * (cur_hi - cur_lo) or not shrink):
            return False
        # headroom on the side that grew: a drag that grows the data a little does not rescale (a full
        # redraw of axes and ticks) on every step.  When the data outgrow the limits a second time while
        # dragging (shrink=False) before the limits were fitted at rest, that side gets as much again as
        # the old limits spanned: data growing steadily (a gain swept over decades on a log slider)
        # rescale a few times per drag rather than every other move (LQR and MRAC: 9-16 of 40 moves
        # with 20 % only, 6-10 so), and a click on the track, after a rest, still gets the tight 20 %
        old = cur_hi - cur_lo
        grow_lo = lo < cur_lo and span >= 0.3 * old
        grow_hi = hi > cur_hi and span >= 0.3 * old
        again = not shrink and getattr(ax, "_uuv_grew_in_drag", False)
        room = (lambda grew: 0.06 * span if not grew else (max(0.2 * span, old) if again else 0.2 * span))
        new_lo, new_hi = lo - room(grow_lo), hi + room(grow_hi)
        ax._uuv_grew_in_drag = not shrink
        if not shrink:
            # while dragging the limits only grow, on both sides: refitting the side that did not grow would
            # take back room the next move needs (LQR's thrust alternated between [-0.5, 4.6] and [-5.7, 3.1])
            new_lo, new_hi = min(new_lo, cur_lo), max(new_hi, cur_hi)
        ax.set_ylim(new_lo, new_hi)
        return True

    # -- drawing
    def _data_artists(self, ax=None):
        """What changes between updates: lines, guides, bounds and bands (per axes, in draw order).

        Everything else, legends included, sits outside the data area or below the data (grid,
        spines), so painting these on the background gives the pixels of a full draw.
        """
        arts = set()
        for name in self.panels:
            arts.update(self.lines[name] + self.guides[name] + self.bounds[name] + self.bands[name])
        out = []
        for a in (self.axes[n] for n in self.panels):
            # Axes.draw sorts its children by zorder (a stable sort): draw them in that same order
            out += sorted((c for c in a.get_children() if c in arts), key=lambda c: c.get_zorder())
        return out

    def redraw(self, full=False, axes=()):
        """Show the current state: one frame, always a complete image of the figure.

        On an Agg-based canvas (Agg, ipympl) the axes, ticks and labels are rendered once into a
        background (again when the limits, a title or the canvas size change), and each update
        paints the data artists on a copy of it, in the order a full draw uses: the buffer is
        pixel for pixel what ``canvas.draw()`` gives.  When only some axes changed their limits
        (``axes``: their names), only those are rendered again into the background, over their own
        area, when that area overlaps nothing else (a full render of the four panels is 40-80 ms,
        mostly tick labels; one panel about a quarter of that).  The last :data:`BACKGROUNDS_KEPT`
        backgrounds are kept by the state they show (limits, scales, titles, canvas size): going back to
        one restores it instead of rendering it.  Under ipympl the frame is then sent as a
        *full* image (never a difference against a frame the browser may have dropped).  Nothing
        is marked animated, so ``fig.savefig`` to PDF/SVG/EPS draws everything.  Other canvases
        get ``draw_idle``.
        """
        from matplotlib.backends.backend_agg import FigureCanvasAgg

        self.n_draws += 1
        canvas = self.fig.canvas
        if not isinstance(canvas, FigureCanvasAgg) or REDRAW_MODE == "idle":
            canvas.draw_idle()
            return
        key = (canvas.get_width_height(physical=True), self._titles_key())
        data = self._data_artists()
        state = self._bg_state(key)
        # another state than the current background's, rendered before (a click back to a value shown a
        # moment ago): the same state paints the same pixels, so its background is restored, not rendered
        kept = self._bg_cache.pop(state, None) if not full and state != self._bg_state_now else None
        rendered = self.n_backgrounds
        if kept is not None:
            self._background, self._extents = kept
            self.n_restored += 1
            canvas.restore_region(self._background)
        elif full or self._background is None or key != self._bg_state_now[0] or \
                (axes and not self._render_axes(canvas, [self.axes[n] for n in axes], data)):
            self._render_background(canvas, data)
        else:
            canvas.restore_region(self._background)
        if kept is not None or self.n_backgrounds != rendered:
            self._bg_state_now = state
            self._bg_cache.pop(state, None)
            self._bg_cache[state] = (self._background, self._extents)     # the newest last
            while len(self._bg_cache) > BACKGROUNDS_KEPT:
                del self._bg_cache[next(iter(self._bg_cache))]
        for a in data:
            self.fig.draw_artist(a)
        self.fig.stale = False
        _send_full_frame(canvas)

    def _titles_key(self):
        return tuple(self.titles[n].get_text() for n in self.panels)

    def _bg_state(self, key):
        """What the background's pixels depend on: canvas size and titles (``key``), and per axes its
        limits, scale (and the symlog threshold), legend and number of children."""
        return key, tuple((a.get_xlim(), a.get_ylim(), a.get_yscale(), getattr(a, "_uuv_linthresh", None),
                           a.get_legend() is not None, len(a.get_children())) for a in self.fig.axes)

    def _render_background(self, canvas, data):
        """Render everything but the data: the background; also the figure's own patch alone (``_blank``)."""
        from matplotlib.backends.backend_agg import FigureCanvasAgg

        others = [c for c in self.fig.get_children() if c is not self.fig.patch and c.get_visible()]
        for a in data:
            a.set_animated(True)
        try:
            for c in others:
                c.set_visible(False)
            try:
                FigureCanvasAgg.draw(canvas)      # render only (an ipympl draw() would also send a frame)
                self._blank = np.asarray(canvas.get_renderer().buffer_rgba()).copy()
            finally:
                for c in others:
                    c.set_visible(True)
            FigureCanvasAgg.draw(canvas)
        finally:
            for a in data:
                a.set_animated(False)
        renderer = canvas.get_renderer()
        self._extents = {ax: ax.get_tightbbox(renderer) for ax in self.fig.axes}
        self._background = canvas.copy_from_bbox(self.fig.bbox)
        self.n_backgrounds += 1

    def _render_axes(self, canvas, axes, data):
        """Render only ``axes`` again into the background (and any axes whose area, old or new, comes
        within 2 px of theirs); False (nothing done) if that takes in every axes or touches anything
        else in the figure: a full render must then paint."""
        from matplotlib.axes import Axes
        from matplotlib.transforms import Bbox

        renderer = canvas.get_renderer()
        h, w = self._blank.shape[:2]
        # the areas now: new for the axes whose limits changed, as last rendered for the others
        now = dict(self._extents)
        now.update({ax: ax.get_tightbbox(renderer) for ax in axes})
        todo, new, regions = list(axes), {}, {}
        while todo:
            ax = todo.pop()
            if ax in regions:
                continue
            if ax not in self._extents:
                return False
            new[ax] = now[ax]
            b = Bbox.union([self._extents[ax], new[ax]])
            # whole pixels, 2 px wider on every side (antialiasing bleeds about one pixel past an extent)
            x0, x1 = max(0, int(np.floor(b.x0)) - 2), min(w, int(np.ceil(b.x1)) + 2)
            y0, y1 = max(0, int(np.floor(b.y0)) - 2), min(h, int(np.ceil(b.y1)) + 2)
            regions[ax] = (x0, x1, y0, y1)
            region = Bbox([[x0, y0], [x1, y1]])
            todo += [other for other, ext in self._extents.items()
                     if other not in regions and (region.overlaps(ext) or region.overlaps(now[other]))]
            for c in self.fig.get_children():
                if not isinstance(c, Axes) and c is not self.fig.patch and c.get_visible() and \
                        region.overlaps(c.get_window_extent(renderer)):
                    return False
        if len(regions) >= len(self.fig.axes):
            return False
        canvas.restore_region(self._background)
        buf = np.asarray(renderer.buffer_rgba())
        for a in data:
            a.set_animated(True)
        try:
            # clear every area to what the figure patch alone paints (rows count from the top), then draw
            # the axes: where two areas overlap, both axes paint it again
            for x0, x1, y0, y1 in regions.values():
                buf[h - y1:h - y0, x0:x1] = self._blank[h - y1:h - y0, x0:x1]
            for ax in regions:
                self.fig.draw_artist(ax)
        finally:
            for a in data:
                a.set_animated(False)
        self._extents = {**self._extents, **new}      # a new dict: the one kept with the old background stays
        self._background = canvas.copy_from_bbox(self.fig.bbox)
        self.n_backgrounds += 1
        self.n_partial += 1
        return True


#: Backgrounds a StepFigure keeps, by the state they show (each a copy of the canvas: 0.8 MB for the explorer's
#: 520x380 figure, 3.2 MB at device scale factor 2).  Clicks back and forth between two slider values return to
#: limits rendered a moment ago: LQR's q_I, clicked at 60 % and 30 % of its track, rendered a panel again on every
#: other click and MRAC's on every other rest; with the backgrounds kept, only the first round trip renders.
BACKGROUNDS_KEPT = 4

#: "push" (default): paint the data on the saved background and push the complete frame;
#: "idle": ``draw_idle`` (the browser asks for a full draw; still full frames, see ``_force_full_frames``).
#: Only to measure the two side by side (``UUVLIB_REDRAW=idle`` in the kernel's environment).
REDRAW_MODE = os.environ.get("UUVLIB_REDRAW", "push")

def _png(pixels, level=None):
    """RGBA ``pixels`` (h, w, 4) uint8 as a PNG: filter "none" on every row, one zlib stream at ``level``.

    Lossless (the browser decodes exactly these bytes); at zlib level 1 a figure (mostly flat colour)
    encodes in about half the time PIL takes to *store* it, and about 20 times smaller (measured:
    benchmarks/explorer_kernel.py), so the socket, the server and the browser also carry less.
    """
    import struct
    import zlib

    h, w, _ = pixels.shape
    rows = np.empty((h, 1 + 4 * w), np.uint8)
    rows[:, 0] = 0                                  # filter type 0 (none) before each row
    rows[:, 1:] = pixels.reshape(h, 4 * w)

    def chunk(tag, data):
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)

    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 6, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(rows.data, PNG_LEVEL if level is None else level)) + chunk(b"IEND", b""))


#: zlib level of the frames pushed to the browser (1: fastest that still compresses)
PNG_LEVEL = 1


def _send_full_frame(canvas):
    """ipympl / webagg: push the renderer's buffer to the browser as one complete PNG.

    Not before an ipympl front end has said it is there (``syncing_data_url`` is then still True, and
    ipympl would store the frame as a malformed ``_data_url`` that leaves the view at 0 x 0 px); the
    front end asks for its first frame itself.
    """
    if getattr(canvas, "syncing_data_url", False):
        return
    manager = getattr(canvas, "manager", None)
    if not hasattr(canvas, "_force_full") or manager is None or not getattr(manager, "web_sockets", None):
        return
    # what refresh_all()/get_diff_image() do for a full frame, with a cheaper encoder (:func:`_png`):
    # encoding was the largest cost of an update after the simulation; the image is the same
    pixels = np.asarray(canvas.get_renderer().buffer_rgba())
    canvas.set_image_mode("full")
    canvas._last_buff = pixels.view(np.uint32).squeeze(2).copy()
    canvas._force_full = False
    canvas._png_is_old = False
    data = _png(pixels)
    for socket in manager.web_sockets:
        socket.send_binary(data)


def _force_full_frames(event):
    """draw_event hook: the frame that follows any draw (ipympl's own, on refresh/resize) is complete."""
    canvas = event.canvas
    if hasattr(canvas, "_force_full"):
        canvas._force_full = True


def plot_step(result, panels=("p", "v", "thrust"), **kwargs) -> StepFigure:
    """Plot one run on a new :class:`StepFigure` and return it (``.fig`` saves to PNG/PDF/SVG/EPS).

    Every panel must be one the run can show: ``"theta_hat"`` needs an MRAC run, ``"s"`` a
    sliding-mode run, and so on (a ``ValueError`` lists the panels this run has).
    """
    if not isinstance(panels, str) and hasattr(panels, "__iter__"):
        panels = tuple(panels)
        odd = [p for p in panels if not isinstance(p, str)]
        if odd:
            raise TypeError(f"panels must be a sequence of panel names (strings) among {sorted(PANELS)}; "
                            f"got {odd[0]!r:.60}")
    _check_result_panels(result, _check_panels(panels))
    return StepFigure(panels, **kwargs).update(result)


def _check_result_panels(result, panels):
    """Refuse, before a figure is made, panels whose signals ``result`` did not record."""
    if not all(hasattr(result, a) for a in ("t", "p", "v", "thrust", "signals", "controller")):
        raise TypeError(f"result must be a uuvlib.SimResult (what uv.simulate returns); got {type(result).__name__}")

    def shows(name):
        try:
            _series(result, name)
        except (KeyError, IndexError, TypeError):
            return False
        return True

    missing = [name for name in panels if not shows(name)]
    if missing:
        who = getattr(result.controller, "name", type(result.controller).__name__)
        have = [name for name in PANELS if shows(name)]
        raise ValueError(f"panels {missing} need signals that this run ({who}) does not record (e.g. 'theta_hat' "
                         f"is MRAC's, 's' sliding mode's); the panels this run can show: {', '.join(have)}")


def plot_envelope(ax, t, Y, color=None, label=None, quantiles=(0.05, 0.95)):
    """The median of a batch ``Y`` (n, k) as a line, the ``quantiles`` band shaded, min and max thin.

    The legend entry says that the line is the median (``label + " (median)"``).
    """
    Y = np.asarray(Y)
    lo, med, hi = np.quantile(Y, [quantiles[0], 0.5, quantiles[1]], axis=0)
    lab = None if label is None else f"{label} (median)"
    (ln,) = ax.plot(t, med, color=color, label=lab, lw=1.4)
    q = f"{100 * quantiles[0]:g}–{100 * quantiles[1]:g} %"
    ax.fill_between(t, lo, hi, color=ln.get_color(), alpha=0.2, lw=0,
                    label=None if label is None else f"{label}, {q} of {Y.shape[0]}")
    ax.plot(t, Y.min(axis=0), color=ln.get_color(), lw=0.5, alpha=0.6)
    ax.plot(t, Y.max(axis=0), color=ln.get_color(), lw=0.5, alpha=0.6)
    return ln


def compare_figure(results: dict, figsize=(9.0, 6.5)):
    """Position, velocity and thrust of several single runs ``{label: SimResult}``, one figure."""
    import matplotlib.pyplot as plt

    if not isinstance(results, dict) or not results:
        raise ValueError(f"results must be a non-empty dict {{label: SimResult}}; got {results!r}")
    fig, axes = plt.subplots(3, 1, sharex=True, figsize=figsize)
    for label, res in results.items():
        axes[0].plot(res.t, res.p, label=label, lw=1.3)
        axes[1].plot(res.t, res.v, lw=1.3)
        axes[2].plot(res.t, res.thrust, lw=1.3)
    first = next(iter(results.values()))
    axes[0].plot(first.t, first.r, "k--", lw=0.9, label="r")
    for ax, lab in zip(axes, ("p [m]", "v [m/s]", "T [N]")):
        ax.set_ylabel(lab, fontsize=FONT)
        ax.tick_params(labelsize=FONT)
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("t [s]", fontsize=FONT)
    axes[0].legend(fontsize=FONT, ncol=3)
    fig.tight_layout()
    return fig
