"""Kernel time per slider move of each chapter's StepExplorer, beside a bare ipympl baseline (same process).

    PYTHONPATH=. python benchmarks/explorer_kernel.py [--moves 40] [--dpr 2] [--json artifacts/explorer-kernel.json]

No kernel and no browser: the widgets are created without a front end (ipywidgets' dummy comm), the
figures on ipympl's canvas marked as connected (``syncing_data_url = False``), so every update does
the work it does in JupyterLab up to the socket: simulate, the band, the figure, the PNG frame, the
readout.  A "move" sets the first gain slider to the next value of a sweep over its range (as a drag
does) and is timed with ``time.perf_counter`` around the assignment.  Then six clicks as the browser
test makes them (at 60 % and 30 % of the track, alternately, resting in between): ms per click and how
many partial re-renders each click caused (panels whose limits grew; "full": the whole background;
"kept": a background rendered before for the same limits, restored).

Baseline (the issue's transport baseline, kernel side): one 520x380 ipympl figure with one
2,000-point line; a move is ``set_ydata`` + ``draw_idle`` + the draw the front end then asks for
(``handle_draw``: a full Agg draw and ipympl's PNG frame).  Printed per explorer: median/p90 ms per
move, the baseline's median/p90 measured right before it, their ratio, and the load average.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import statistics
import sys
import time

os.environ.setdefault("UUVLIB_PROGRESS", "0")
import matplotlib  # noqa: E402

matplotlib.use("module://ipympl.backend_nbagg")
import numpy as np  # noqa: E402


DPR = 1.0


def _connect(fig):
    """Behave as if a front end had said "initialized": frames are encoded and sent (to the dummy comm), at
    the device pixel ratio ``DPR`` (``--dpr``; the message a browser sends on a high-density screen)."""
    c = fig.canvas
    if hasattr(c, "syncing_data_url"):
        c.syncing_data_url = False
    if DPR != 1.0:
        c.handle_set_device_pixel_ratio({"device_pixel_ratio": DPR})
    return c


def baseline(moves):
    import matplotlib.pyplot as plt

    with plt.ioff():
        fig = plt.figure(figsize=(5.2, 3.8), dpi=100)
    ax = fig.add_subplot()
    x = np.linspace(0.0, 30.0, 2000)
    (ln,) = ax.plot(x, np.sin(x))
    ax.set_ylim(-2.2, 2.2)
    c = _connect(fig)
    c.draw()
    out = []
    for i in range(moves):
        t0 = time.perf_counter()
        ln.set_ydata(np.sin(x + 0.05 * i) * (1 + 0.01 * i % 1))
        c.draw_idle()
        c.handle_draw({"type": "draw"})
        out.append(1e3 * (time.perf_counter() - t0))
    plt.close(fig)
    return out


def explorer(C, moves, **kw):
    import uuvlib as uv

    with contextlib.redirect_stdout(io.StringIO()):
        ex = uv.widgets.StepExplorer(C, **kw)
    _connect(ex.figure.fig)
    name = ex.gain_specs[0].name
    s = ex.sliders[name]
    lo, hi = s.min, s.max
    if ex.gain_specs[0].log:
        lo, hi = 10 ** lo, 10 ** hi
        grid = np.geomspace(max(lo, 10 ** ex.gain_specs[0].default / 3), min(hi, 10 ** ex.gain_specs[0].default * 3),
                            moves)
    else:
        d = ex.gain_specs[0].default
        grid = np.linspace(max(lo, 0.5 * d), min(hi, 1.5 * d + s.step), moves)
    s.value = grid[0]    # warm up (numba compile, first background)
    ex.timings.clear()
    ex.figure.n_backgrounds = 0
    out = []
    for v in grid[1:]:
        t0 = time.perf_counter()
        s.set_state({"value": float(v)})       # as a message from the browser does (a drag: interactive)
        out.append(1e3 * (time.perf_counter() - t0))
    ex.settle()
    parts = {k: statistics.median(t[k] for t in ex.timings) for k in ex.timings[0]} if ex.timings else {}
    n_art = sum(len(a.get_children()) for a in ex.figure.fig.axes)
    parts["backgrounds"] = ex.figure.n_backgrounds
    parts["rest"] = statistics.median(ex.rest_timings) if ex.rest_timings else float("nan")
    return out, parts, n_art, ex


def clicks(ex, n=6):
    """Clicks on the first gain slider's track as the browser test makes them (alternately at 60 % and 30 % of
    the track, the sliders resting in between): ms per click and the panels rendered again per click (limits
    that grew), each followed by the rest (``settle``: limits fitted again, the full readout)."""
    s = ex.sliders[ex.gain_specs[0].name]
    F = ex.figure
    out, panels = [], []
    for i in range(n):
        v = s.min + (s.max - s.min) * (0.3 if i % 2 else 0.6)
        if ex.gain_specs[0].log:            # a FloatLogSlider's min and max are exponents, its value is not
            v = 10.0 ** v
        before = F.n_partial, F.n_backgrounds, F.n_restored
        t0 = time.perf_counter()
        s.set_state({"value": float(v)})
        out.append(1e3 * (time.perf_counter() - t0))
        panels.append("full" if F.n_backgrounds - before[1] > F.n_partial - before[0] else
                      "kept" if F.n_restored > before[2] else F.n_partial - before[0])
        ex.settle()
    return out, panels


def _q(xs, q):
    return float(np.quantile(xs, q))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--moves", type=int, default=40)
    ap.add_argument("--json", default=None)
    ap.add_argument("--only", default=None, help="comma-separated class names (PID,MRAC,...)")
    ap.add_argument("--dpr", type=float, default=1.0, help="device pixel ratio of the (simulated) screen: 1 or 2")
    a = ap.parse_args(argv)
    global DPR
    DPR = a.dpr
    import uuvlib as uv

    classes = [uv.PID, uv.Backstepping, uv.FeedbackLinearization, uv.SlidingMode, uv.LQR, uv.MRAC]
    if a.only:
        classes = [C for C in classes if C.__name__ in a.only.split(",")]
    baseline(5)
    rows = []
    print(f"{'explorer':24s} {'kernel ms/move':>16s} {'baseline ms':>13s} {'ratio':>12s}  "
          f"{'run/band/plot/readout/rest ms, backgrounds':>30s} artists  load  click ms (median; re-renders per click)")
    for C in classes:
        b = baseline(a.moves)
        k, parts, n_art, ex = explorer(C, a.moves)
        ck, cpanels = clicks(ex)
        load = os.getloadavg()[0]
        r = {"explorer": C.__name__, "median_ms": statistics.median(k), "p90_ms": _q(k, 0.9),
             "baseline_median_ms": statistics.median(b), "baseline_p90_ms": _q(b, 0.9),
             "parts_median_ms": parts, "artists": n_art, "load1": load,
             "click_ms": ck, "click_median_ms": statistics.median(ck), "click_rerendered": cpanels}
        r["ratio_median"] = r["median_ms"] / r["baseline_median_ms"]
        r["ratio_p90"] = r["p90_ms"] / r["baseline_p90_ms"]
        rows.append(r)
        pp = "/".join(f"{parts.get(x, float('nan')):.1f}" for x in ("run", "band", "plot", "readout", "rest"))
        pp += f" bg={parts.get('backgrounds')}"
        print(f"{C.__name__:24s} {r['median_ms']:7.1f} / {r['p90_ms']:6.1f} {r['baseline_median_ms']:6.1f} / "
              f"{r['baseline_p90_ms']:5.1f} {r['ratio_median']:5.2f} / {r['ratio_p90']:4.2f}  {pp:>18s} "
              f"{n_art:7d}  {load:.2f}  {r['click_median_ms']:5.1f} ({','.join(map(str, cpanels))})")
        sys.stdout.flush()
    if a.json:
        os.makedirs(os.path.dirname(a.json) or ".", exist_ok=True)
        with open(a.json, "w") as f:
            json.dump({"moves": a.moves, "dpr": a.dpr, "rows": rows, "loadavg": os.getloadavg()}, f, indent=1)
    return rows


if __name__ == "__main__":
    main()
