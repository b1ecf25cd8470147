"""Each chapter's StepExplorer in JupyterLab in headless Chromium, moved with the real mouse.

For every chapter notebook that builds a ``StepExplorer``, its explorer cell runs in a small
notebook (``%matplotlib widget``, ``import uuvlib as uv``, the cell itself), at three screens:
``laptop`` (1366x768, device scale factor 1, JupyterLab's file browser open), ``hidpi``
(1366x768, factor 2: Retina and 150-200 % laptops) and ``narrow`` (1024x700: the layout is checked
with the file browser open -- the figure moves below the sliders; its top must be in view, how
much of it needs a scroll is reported -- and then closed).  Then, with Playwright's mouse (no key presses):

* 2 s drags of the first gain slider (by the clock, there and back: a mouse move every 1/60 s, or as
  often as the browser takes them) and clicks
  on its track (how many: ``WORK``); after each, once the kernel and the browser are idle, the browser's canvas
  pixels must equal the kernel's own figure buffer (``fig.canvas.buffer_rgba()``, saved by code
  executed in the kernel): **0 differing pixels** (a stale or dropped partial frame leaves
  "ghost" curves);
* layout: the sliders, the readout and the figure do not overlap one another, no slider row
  overlaps another, the figure is not wider than its output area, and with the explorer's top
  scrolled to the top of the notebook the whole figure and the readout are in view with the first slider;
* in view together (``test_slider_figure_and_readout_in_view_together``, plant section open): every
  slider, scrolled to, is in view with the whole figure and the readout (or its line of key figures) at
  1366x768 and 1024x700 (file browser open; at 1024 also closed) and in a 515 px split panel; no label or
  value cut; nothing scrolls sideways.  Screenshots: ``artifacts/browser/explorer-layout-<chapter>-<size>.png``.

Before the chapters, at each device scale factor, the same is done with the transport baseline
(``BASELINE_CELL``: a bare ipympl 520x380 figure, one 2,000-point line, ``set_ydata`` + ``draw_idle``
from a slider), in the same browser session; its frames must equal the kernel's too.

Reported, not asserted (printed and written to ``artifacts/browser/explorer-timing.json``): per
chapter and screen, the ratios of its frame rate and click latency to the baseline's, the load average, the median click -> new frame latency, the frames per second while dragging,
how long the last frame comes after the mouse is released, the kernel's time per update, and, while
dragging, how busy the machine's cores were and each part's CPU time per frame (browser, kernel,
JupyterLab server, the test's own driver: ``cpu_use.py``).
Screenshots of the explorer as a student sees it (taken once the frame equals the kernel's):
``artifacts/browser/explorer-<chapter>-<screen>.png``.
"""

from __future__ import annotations

import os
import base64
import io
import json
import re
import statistics
import time

import cpu_use
import numpy as np
import pytest
from labtools import wait_for_kernel
from test_notebooks_in_browser import JS_FIND, JS_OPEN, JS_RUN, JS_STATE, SKIP_TAGS

pytestmark = pytest.mark.browser

SCREENS = {"laptop": (1366, 768, 1), "hidpi": (1366, 768, 2), "narrow": (1024, 700, 1)}
#: per screen: (2 s drags, clicks on the track); the laptop screen is the one the timings are for
WORK = {"laptop": (2, 6), "hidpi": (2, 3), "narrow": (1, 2)}
DRAG_SECONDS = 2.0
MOVES_PER_SECOND = 60
IDLE_MS = 700            # no new frame for this long (and the kernel answered): idle
RUN_TIMEOUT = 300.0      # s, limits against hanging only
IDLE_TIMEOUT = 60.0

JS_EXEC = JS_FIND + """
async (args) => {
  const k = find(args.path).sessionContext.session.kernel;
  let out = '';
  const f = k.requestExecute({code: args.code, silent: false, store_history: false});
  f.onIOPub = (msg) => {
    const t = msg.header.msg_type, c = msg.content;
    if (t === 'stream') out += c.text;
    if (t === 'error') out += `ERROR ${c.ename}: ${c.evalue}`;
  };
  await f.done;
  return out;
}"""

# the explorer: .uuv-explorer (or, for an older uuvlib, the output with sliders and a figure)
JS_ROOT = """
const uuvRoot = () => document.querySelector('.uuv-explorer') ||
  Array.from(document.querySelectorAll('.jp-OutputArea-output')).find(o =>
      o.querySelector('.widget-slider') && o.querySelector('.jupyter-matplotlib'));
const uuvCanvas = () => { const r = uuvRoot();
  return r && r.querySelector('.jupyter-matplotlib-canvas-div canvas'); };
"""

JS_INSTRUMENT = "() => {" + JS_ROOT + """
  const c = uuvCanvas();
  if (!c) return false;
  window.__uuvFrames = window.__uuvFrames || [];
  if (!c.__uuvHooked) {
    const ctx = c.getContext('2d'), draw = ctx.drawImage.bind(ctx);
    ctx.drawImage = (...a) => { window.__uuvFrames.push(performance.now()); return draw(...a); };
    c.__uuvHooked = true;
  }
  window.__uuvDown = [];
  document.addEventListener('mousedown', () => window.__uuvDown.push(performance.now()), true);
  window.__uuvMoves = 0;
  document.addEventListener('mousemove', () => { window.__uuvMoves += 1; }, true);
  return true;
}"""

JS_PIXELS = "() => {" + JS_ROOT + """
  const c = uuvCanvas();
  return c ? {w: c.width, h: c.height, url: c.toDataURL('image/png'),
              cssW: c.getBoundingClientRect().width, cssH: c.getBoundingClientRect().height} : null;
}"""

JS_LAYOUT = "() => {" + JS_ROOT + """
  const r = uuvRoot(); if (!r) return null;
  const box = (e) => { if (!e) return null; const b = e.getBoundingClientRect();
                       return {x: b.left, y: b.top, w: b.width, h: b.height}; };
  const out = r.closest('.jp-OutputArea-output') || r;
  const nb = r.closest('.jp-Notebook') || document.querySelector('.jp-Notebook');
  const rows = Array.from(r.querySelectorAll('.widget-slider')).filter(s => s.offsetParent !== null);
  return {root: box(r), output: box(out), notebook: box(nb),
          window: {x: 0, y: 0, w: window.innerWidth, h: window.innerHeight},
          controls: box(r.querySelector('.uuv-controls')), readout: box(r.querySelector('.uuv-readout')),
          figure: box(r.querySelector('.jupyter-matplotlib-canvas-div')),
          header: box(Array.from(r.querySelectorAll('.jupyter-matplotlib-header'))
                           .find(h => h.offsetParent !== null && h.getBoundingClientRect().height > 0)),
          rows: rows.map(box), labels: rows.map(s => box(s.querySelector('.widget-label'))),
          values: rows.map(s => box(s.querySelector('.widget-readout')))};
}"""


def _explorer_cells():
    """``{chapter stem: source of the cell that builds and shows its explorer}``."""
    import os
    from pathlib import Path

    nb_dir = Path(os.environ.get("UUVLIB_NOTEBOOK_DIR") or Path(__file__).resolve().parents[2] / "notebooks")
    out = {}
    for nb in sorted(nb_dir.glob("*.ipynb")):
        for cell in json.loads(nb.read_text())["cells"]:
            src = "".join(cell["source"])
            if cell["cell_type"] == "code" and re.search(r"StepExplorer\(", src) and \
                    re.search(r"^\s*ex\s*$", src, re.M):
                out[nb.stem] = src
                break
    return out


CHAPTER_CELLS = _explorer_cells()

#: The transport baseline (issue 21), measured in the same browser session as the explorers: a bare ipympl
#: figure of the explorers' size (520x380) with one 2,000-point line, updated from an ipywidgets slider by
#: ``set_ydata`` + ``draw_idle``. ``ex`` carries what the probes read (its figure, its update count, its times).
BASELINE = "baseline"
BASELINE_CELL = """\
import time, types
import ipywidgets as W
import matplotlib.pyplot as plt
with plt.ioff():
    _fig = plt.figure(figsize=(5.2, 3.8), dpi=100)
for _t in ("header_visible", "toolbar_visible", "footer_visible"):
    setattr(_fig.canvas, _t, False)
_ax = _fig.add_subplot()
_x = np.linspace(0.0, 30.0, 2000)
(_ln,) = _ax.plot(_x, np.sin(_x))
_ax.set_ylim(-2.2, 2.2)
_s = W.FloatSlider(value=1.0, min=0.0, max=3.0, step=0.01, description="phase", continuous_update=True)
ex = types.SimpleNamespace(figure=types.SimpleNamespace(fig=_fig), n_updates=0, n_changes=0, timings=[])
def _on(change):
    ex.n_changes += 1
    t0 = time.perf_counter()
    _ln.set_ydata(np.sin(_x + change["new"]))
    _fig.canvas.draw_idle()
    ex.n_updates += 1
    ex.timings.append({"total": 1e3 * (time.perf_counter() - t0)})
_s.observe(_on, "value")
W.VBox([_s, _fig.canvas])
"""


def _write_notebook(root, name, explorer_src):
    cells = ["%matplotlib widget\nimport numpy as np\nimport uuvlib as uv\nnom = uv.VehicleParams()", explorer_src]
    nb = {"cells": [{"cell_type": "code", "execution_count": None, "metadata": {}, "outputs": [],
                     "source": c} for c in cells],
          "metadata": {"kernelspec": {"name": "python3", "display_name": "Python 3", "language": "python"}},
          "nbformat": 4, "nbformat_minor": 5}
    (root / name).write_text(json.dumps(nb))


def _open_and_run(page, lab, name, workspace):
    """Open notebook ``name`` in JupyterLab workspace ``workspace``, run all its cells, wait until the
    explorer is drawn; returns the last page state."""
    page.goto(f"{lab.url}/lab/workspaces/{workspace}?reset&token={lab.token}")
    page.wait_for_function("() => window.jupyterapp !== undefined", timeout=120_000)
    page.evaluate(JS_OPEN, name)
    args = {"path": name, "skipTags": list(SKIP_TAGS)}
    wait_for_kernel(page, JS_STATE, args)
    page.evaluate(JS_RUN, args)
    deadline = time.monotonic() + RUN_TIMEOUT
    while True:
        s = page.evaluate(JS_STATE, args)
        if s["run"]["done"] and s["kernel"] == "idle" and s["canvases"] >= 1 and s["loading"] == 0:
            return s
        if time.monotonic() > deadline:
            pytest.fail(f"{name}: explorer not rendered after {RUN_TIMEOUT:.0f} s: {s}", pytrace=False)
        page.wait_for_timeout(300)


def _decode_png(data_url):
    from PIL import Image

    raw = base64.b64decode(data_url.split(",", 1)[1])
    return np.asarray(Image.open(io.BytesIO(raw)).convert("RGBA"))


def _overlap(a, b):
    if not a or not b:
        return 0.0
    w = min(a["x"] + a["w"], b["x"] + b["w"]) - max(a["x"], b["x"])
    h = min(a["y"] + a["h"], b["y"] + b["h"]) - max(a["y"], b["y"])
    return max(w, 0.0) * max(h, 0.0)


class Session:
    """One explorer notebook open in one page."""

    def __init__(self, page, lab, path, tmpdir):
        self.page, self.lab, self.path, self.tmpdir = page, lab, path, tmpdir

    def frames(self):
        return self.page.evaluate("() => window.__uuvFrames.length")

    def kernel(self, code):
        out = self.page.evaluate(JS_EXEC, {"path": self.path, "code": code})
        if "ERROR" in out:
            pytest.fail(f"kernel probe failed: {out}", pytrace=False)
        return out

    def wait_idle(self):
        """The kernel has handled every earlier message, and then no frame for IDLE_MS."""
        self.kernel("pass")
        deadline = time.monotonic() + IDLE_TIMEOUT
        last, since = self.frames(), time.monotonic()
        while time.monotonic() < deadline:
            self.page.wait_for_timeout(100)
            n = self.frames()
            if n != last:
                last, since = n, time.monotonic()
            elif time.monotonic() - since > IDLE_MS / 1000:
                return
        pytest.fail(f"frames still arriving {IDLE_TIMEOUT:.0f} s after the last input", pytrace=False)

    def compare(self, what):
        """Differing pixels between the browser's canvas and the kernel's figure buffer, once idle."""
        self.wait_idle()
        f = self.tmpdir / "buffer.npy"
        info = json.loads(self.kernel(
            "import json as _j, numpy as _n\n"
            "_c = ex.figure.fig.canvas\n"
            f"_n.save({str(f)!r}, _n.asarray(_c.buffer_rgba()))\n"
            "print(_j.dumps({'dpr': float(getattr(_c, 'device_pixel_ratio', 1.0)), 'n': ex.n_updates,"
            " 'changes': getattr(ex, 'n_changes', None), 'band': bool(getattr(getattr(ex, 'band_toggle', None),"
            " 'value', False)), 'backgrounds': getattr(ex.figure, 'n_backgrounds', None),"
            " 'timings': [t['total'] for t in getattr(ex, 'timings', [])]}))").strip().splitlines()[-1])
        self.wait_idle()
        kernel_buf = np.load(f)
        shot = self.page.evaluate(JS_PIXELS)
        browser = _decode_png(shot["url"])
        if browser.shape != kernel_buf.shape:
            wrong = kernel_buf.shape[0] * kernel_buf.shape[1]
        else:
            wrong = int(np.count_nonzero(np.any(browser != kernel_buf, axis=-1)))
        return {"what": what, "wrong_pixels": wrong, "fraction": wrong / max(kernel_buf.shape[0] * kernel_buf.shape[1], 1),
                "browser_shape": list(browser.shape), "kernel_shape": list(kernel_buf.shape),
                "dpr": info["dpr"], "updates": info["n"], "slider_changes": info.get("changes"),
                "band": info.get("band"), "backgrounds": info.get("backgrounds"), "kernel_ms": info["timings"]}

    def handle(self):
        root = self.page.locator(".uuv-explorer").first
        if root.count() == 0:
            root = self.page.locator(".jp-OutputArea-output:has(.widget-slider)").first
        slider = root.locator(".widget-slider").first
        return slider, slider.locator(".noUi-handle").first, slider.locator(".noUi-base, .noUi-target").first

    def changes(self):
        """Slider values the kernel has received so far (``ex.n_changes``)."""
        return int(self.kernel("print(ex.n_changes)").strip().splitlines()[-1])

    def drag(self, direction):
        """A real 2 s mouse drag of the first slider's handle; returns timing of the frames it caused.

        Paced by the clock: the handle follows its path (to ``x1`` and half way back) in DRAG_SECONDS
        whatever the browser's speed, with a move every 1/MOVES_PER_SECOND s or, when the browser takes
        longer to accept one, as often as it does (reported: the moves the page received per second, and
        the slider values that reached the kernel per second)."""
        _, handle, track = self.handle()
        hb, tb = handle.bounding_box(), track.bounding_box()
        x0, y = hb["x"] + hb["width"] / 2, hb["y"] + hb["height"] / 2
        x1 = tb["x"] + tb["width"] * (0.85 if direction > 0 else 0.15)
        before, changes0 = self.frames(), self.changes()
        mouse = self.page.mouse
        mouse.move(x0, y)
        mouse.down()
        moves0 = self.page.evaluate("() => window.__uuvMoves")
        cpu0 = cpu_use.snapshot(self.lab.proc.pid)
        t_start = self.page.evaluate("() => performance.now()")
        begin, sent = time.monotonic(), 0
        while True:
            f = min((time.monotonic() - begin) / DRAG_SECONDS, 1.0)
            x = x0 + (x1 - x0) * (2 * f if f <= 0.5 else 1.0 - (f - 0.5))
            mouse.move(x, y)
            sent += 1
            if f >= 1.0:
                break
            wait = begin + sent / MOVES_PER_SECOND - time.monotonic()
            if wait > 0:
                time.sleep(wait)
        t_end = self.page.evaluate("() => performance.now()")
        cpu1 = cpu_use.snapshot(self.lab.proc.pid)
        moves = self.page.evaluate("() => window.__uuvMoves") - moves0
        mouse.up()
        self.wait_idle()
        stamps = self.page.evaluate(f"() => window.__uuvFrames.slice({before})")
        during = [s for s in stamps if t_start <= s <= t_end]
        seconds = max((t_end - t_start) / 1000, 1e-9)
        changes = self.changes() - changes0
        return {"frames_during": len(during), "seconds": seconds, "fps": len(during) / seconds,
                "moves_per_s": moves / seconds, "values_per_s": changes / seconds,
                "frames_per_value": len(stamps) / max(changes, 1),
                "cpu": cpu_use.usage(cpu0, cpu1, len(during)),
                "last_frame_after_release_ms": (max(stamps) - t_end) if stamps else None}

    def clicks(self, count):
        """Clicks on the first slider's track, alternating sides; the latency of each to its first frame."""
        _, _, track = self.handle()
        tb = track.bounding_box()
        lat = []
        for i in range(count):
            self.wait_idle()
            before = self.frames()
            x = tb["x"] + tb["width"] * (0.3 if i % 2 else 0.6)
            self.page.mouse.click(x, tb["y"] + tb["height"] / 2)
            deadline = time.monotonic() + IDLE_TIMEOUT
            while self.frames() == before and time.monotonic() < deadline:
                self.page.wait_for_timeout(10)
            down = self.page.evaluate("() => window.__uuvDown[window.__uuvDown.length - 1]")
            first = self.page.evaluate(f"() => window.__uuvFrames[{before}]")
            if first is not None and down is not None:
                lat.append(first - down)
        return lat


def _layout_problems(lay):
    problems = []
    if lay is None:
        return ["no explorer found"]
    for a, b in (("controls", "readout"), ("controls", "figure"), ("readout", "figure")):
        if lay[a] is None or lay[b] is None:
            problems.append(f"no {a if lay[a] is None else b} element")
        elif _overlap(lay[a], lay[b]) > 1.0:
            problems.append(f"{a} and {b} overlap by {_overlap(lay[a], lay[b]):.0f} px²")
    rows = [r for r in lay["rows"] if r]
    for i in range(len(rows)):
        for j in range(i + 1, len(rows)):
            if _overlap(rows[i], rows[j]) > 1.0:
                problems.append(f"slider rows {i} and {j} overlap")
    fig, out = lay["figure"], lay["output"]
    if fig and fig["x"] + fig["w"] > out["x"] + out["w"] + 1:
        problems.append(f"figure ends {fig['x'] + fig['w'] - out['x'] - out['w']:.0f} px past its output area")
    if lay["header"]:
        problems.append("a 'Figure N' header is shown above the figure")
    return problems


def _in_view(lay):
    """With the first slider at the top: is the whole figure and readout inside the notebook's view?"""
    nb, win = lay["notebook"], lay["window"]
    top, bottom = max(nb["y"], 0), min(nb["y"] + nb["h"], win["h"])
    res = {}
    for k in ("figure", "readout"):
        b = lay[k]
        res[k] = bool(b) and b["y"] >= top - 1 and b["y"] + b["h"] <= bottom + 1
    return res


def _scroll_first_slider_to_top(page):
    """The explorer's top at the top of the notebook's view: the first slider as high as it goes (in one
    column it sits below the figure, which stays at the top of the view while the sliders scroll)."""
    page.evaluate("() => {" + JS_ROOT + """
      uuvRoot().scrollIntoView({block: 'start'});
    }""")
    page.wait_for_timeout(300)


RESULTS = {}


@pytest.fixture(scope="module")
def timing_report(artifacts):
    yield RESULTS
    nan = float("nan")
    print("\nchapter/screen: click->frame median/p90 ms | drag fps | ratios to the baseline at the same screen "
          "(fps, click median) | last frame after release ms | kernel ms/update (median) | load | wrong pixels\n"
          "    while dragging: mouse moves/s the page got, slider values/s that reached the kernel, frames per value | "
          "kernel busy % | machine busy % (steal %) | CPU ms per frame: browser, kernel, server, driver, other | "
          "busiest thread of the browser, of the kernel (% of the time it ran)")
    for key, r in RESULTS.items():
        base = RESULTS.get(f"{BASELINE}/{key.split('/')[1]}", {})
        fps_ratio = r.get("drag_fps", nan) / base["drag_fps"] if base.get("drag_fps") else nan
        click_ratio = r.get("click_median_ms", nan) / base["click_median_ms"] if base.get("click_median_ms") else nan
        r["fps_ratio_to_baseline"], r["click_ratio_to_baseline"] = fps_ratio, click_ratio
        print(f"  {key:32s} {r.get('click_median_ms', nan):5.0f}/{r.get('click_p90_ms', nan):4.0f} | "
              f"{r.get('drag_fps', nan):5.1f} | {fps_ratio:4.2f} {click_ratio:4.2f} | "
              f"{r.get('release_lag_ms', nan):6.0f} | {r.get('kernel_ms', nan):6.1f} | {r.get('load1', nan):4.1f} | "
              f"{r.get('wrong_pixels')}")
        cpu = r.get("cpu_ms_per_frame") or {}
        print(f"  {'':32s} {r.get('moves_per_s', nan):4.1f} {r.get('values_per_s', nan):4.1f} "
              f"{r.get('frames_per_value', nan):4.2f} | {100 * r.get('kernel_busy', nan):3.0f} % | "
              f"{100 * r.get('machine_busy', nan):3.0f} % ({100 * r.get('steal', nan):2.0f} %) | "
              + " ".join(f"{cpu.get(role, nan):5.1f}" for role in cpu_use.ROLES) + " | "
              + ", ".join(f"{b.get('name')} {100 * b.get('busy', nan):.0f} %"
                          for b in (r.get("busiest_thread") or {}).values()))
    (artifacts / "explorer-timing.json").write_text(json.dumps(RESULTS, indent=1))


#: UUVLIB_EXPLORER_SCREENS ("laptop,hidpi") selects screens; .ci/run uses it for the extra Pythons, where the
#: 1024x700 layout check (independent of the Python) would only repeat the README suite's
_SELECTED = [s for s in os.environ.get("UUVLIB_EXPLORER_SCREENS", ",".join(SCREENS)).split(",") if s in SCREENS]


def _cases():
    """Per screen: the baseline first (at the two device scale factors), then every chapter."""
    out = []
    for screen in _SELECTED or list(SCREENS):
        if screen != "narrow":
            out.append(pytest.param(BASELINE, screen, id=f"{BASELINE}-{screen}"))
        out += [pytest.param(c, screen, id=f"{c}-{screen}") for c in sorted(CHAPTER_CELLS)]
    return out


@pytest.mark.parametrize("chapter,screen", _cases())
def test_explorer_frames_equal_the_kernel_figure_and_fit_the_screen(chapter, screen, lab, new_page, artifacts,
                                                                    timing_report, tmp_path):
    width, height, dpr = SCREENS[screen]
    name = f"explorer-{chapter}.ipynb"
    _write_notebook(lab.root, name, BASELINE_CELL if chapter == BASELINE else CHAPTER_CELLS[chapter])
    page = new_page(width, height, dpr)
    s = _open_and_run(page, lab, name, f"explorer-{chapter}-{screen}")
    errors = [c for c in s["cells"] if c["errors"]]
    assert not errors, errors
    assert page.evaluate(JS_INSTRUMENT), "no explorer canvas on the page"
    sess = Session(page, lab, name, tmp_path)
    checks = [sess.compare("after loading")]

    crowded = None
    if screen == "narrow":
        # first with JupyterLab's file browser open (a 590 px output area): stacked, nothing overlaps or
        # overflows, the figure in view with the slider (the readout is below it); then closed
        _scroll_first_slider_to_top(page)
        lay0 = page.evaluate(JS_LAYOUT)
        crowded = {"layout": lay0, "problems": _layout_problems(lay0), "in_view": _in_view(lay0),
                   "figure_cut_px": max(0.0, lay0["figure"]["y"] + lay0["figure"]["h"]
                                        - min(lay0["notebook"]["y"] + lay0["notebook"]["h"], height))}
        page.evaluate("() => window.jupyterapp.shell.collapseLeft()")
        page.wait_for_timeout(800)
    _scroll_first_slider_to_top(page)
    lay = page.evaluate(JS_LAYOUT)
    problems = _layout_problems(lay)
    view = _in_view(lay) if lay else {}

    n_drags, n_clicks = WORK[screen]
    drags = []
    for k in range(n_drags):
        drags.append(sess.drag(+1 if k % 2 == 0 else -1))
        checks.append(sess.compare(f"after drag {k + 1}"))
    lat = sess.clicks(n_clicks)
    checks.append(sess.compare("after the clicks"))
    _scroll_first_slider_to_top(page)
    sess.wait_idle()
    root = page.locator(".uuv-explorer").first
    if root.count():
        root.screenshot(path=str(artifacts / f"explorer-{chapter}-{screen}.png"), animations="disabled")
    else:
        page.screenshot(path=str(artifacts / f"explorer-{chapter}-{screen}.png"))

    kernel_ms = checks[-1]["kernel_ms"]
    RESULTS[f"{chapter}/{screen}"] = {
        "viewport": [width, height], "device_scale_factor": dpr, "load1": os.getloadavg()[0],
        "click_ms": [round(x, 1) for x in lat], "click_median_ms": statistics.median(lat) if lat else float("nan"),
        "click_p90_ms": float(np.quantile(lat, 0.9)) if lat else float("nan"),
        "drag_fps": statistics.median(d["fps"] for d in drags),
        "release_lag_ms": statistics.median(d["last_frame_after_release_ms"] or 0.0 for d in drags),
        # the input side of the frame rate: mouse moves the page got, slider values that reached the kernel
        "moves_per_s": statistics.median(d["moves_per_s"] for d in drags),
        "values_per_s": statistics.median(d["values_per_s"] for d in drags),
        "frames_per_value": statistics.median(d["frames_per_value"] for d in drags),
        "kernel_busy": statistics.median(d["cpu"]["cpu_s"]["kernel"] / max(d["cpu"]["wall_s"], 1e-9) for d in drags),
        "drags": drags, "kernel_ms": statistics.median(kernel_ms) if kernel_ms else float("nan"),
        # while dragging: how busy the machine was, and each part's CPU time per frame (tests/browser/cpu_use.py)
        "machine_busy": statistics.median(d["cpu"]["machine_busy"] for d in drags),
        "steal": statistics.median(d["cpu"]["steal"] for d in drags),
        "cpu_ms_per_frame": {role: statistics.median(d["cpu"]["ms_per_frame"][role] for d in drags)
                             for role in cpu_use.ROLES},
        "busiest_thread": {role: {"name": drags[-1]["cpu"]["busiest_thread"].get(role, {}).get("name"),
                                  "busy": statistics.median(d["cpu"]["busiest_thread"].get(role, {}).get("busy", 0.0)
                                                            for d in drags)} for role in ("browser", "kernel")},
        "wrong_pixels": [c["wrong_pixels"] for c in checks], "checks": checks,
        "layout": lay, "layout_problems": problems, "in_view_with_first_slider": view,
        "file_browser_open": crowded,
        "js_errors": page.js_errors[:5]}

    # the CPU accounting found the processes that made the frames (else its figures would be empty)
    used = {role: sum(d["cpu"]["cpu_s"][role] for d in drags) for role in ("browser", "kernel")}
    assert all(v > 0 for v in used.values()), f"no CPU time found for the browser or the kernel while dragging: {used}"
    wrong = [c for c in checks if c["wrong_pixels"]]
    assert not wrong, ("browser canvas differs from the kernel's figure: " +
                       "; ".join(f"{c['what']}: {c['wrong_pixels']} px ({100 * c['fraction']:.2f} %), "
                                 f"browser {c['browser_shape']} vs kernel {c['kernel_shape']}" for c in wrong))
    if chapter == BASELINE:     # the transport baseline: its timings, and its frames equal the kernel's
        return
    assert not problems, problems
    assert all(view.values()), f"not in view with the first slider at the top: {view}; layout {lay}"
    if crowded is not None:
        assert not crowded["problems"], f"file browser open: {crowded['problems']}"
        # (the chapters with more controls, MRAC's five design sliders, need a scroll for the figure's
        # bottom there: its top must be in view with the slider; the cut is reported)
        fig_box, nb_box = crowded["layout"]["figure"], crowded["layout"]["notebook"]
        assert fig_box["y"] < nb_box["y"] + nb_box["h"] - 100, f"file browser open: figure out of view {fig_box}"


# -- in view together: the slider being moved, the whole figure and the readout (or its line of key figures)

JS_VIEW = "(idx) => {" + JS_ROOT + """
  const r = uuvRoot(); if (!r) return null;
  const box = (e) => { if (!e) return null; const b = e.getBoundingClientRect();
                       return {x: b.left, y: b.top, w: b.width, h: b.height}; };
  const shown = (e) => e && e.offsetParent !== null && e.getBoundingClientRect().height > 0 &&
                       getComputedStyle(e).display !== 'none';
  const rows = Array.from(r.querySelectorAll('.widget-slider')).filter(shown);
  if (idx === -1) return rows.length;
  const row = rows[idx];
  // the explorer's top at the top of the view, then the row scrolled (if needed) just into view
  r.scrollIntoView({block: 'start'});
  row.scrollIntoView({block: 'nearest'});
  const scroller = r.closest('.jp-WindowedPanel-outer') || r.closest('.jp-Notebook');
  const sb = scroller.getBoundingClientRect();
  const view = {x: Math.max(sb.left, 0), y: Math.max(sb.top, 0), w: Math.min(sb.right, innerWidth) - Math.max(sb.left, 0),
                h: Math.min(sb.bottom, innerHeight) - Math.max(sb.top, 0)};
  const out = r.closest('.jp-OutputArea-output') || r;
  const key = r.querySelector('.uuv-keyline'), table = r.querySelector('.uuv-readout');
  const readout = shown(key) ? key : table;
  const label = row.querySelector('.widget-label'), value = row.querySelector('.widget-readout');
  const cut = (e) => e ? e.scrollWidth > e.clientWidth + 1 : false;
  return {view, row: box(row), figure: box(r.querySelector('.jupyter-matplotlib-canvas-div canvas')),
          readout: box(readout), readout_kind: readout === key ? 'key figures' : 'table',
          output: box(out), sideways: out.scrollWidth - out.clientWidth, page_sideways: scroller.scrollWidth - scroller.clientWidth,
          overflowing: Array.from(out.querySelectorAll('*')).filter(e => e.getBoundingClientRect().right >
                         out.getBoundingClientRect().right + 0.5 && e.getBoundingClientRect().width > 0)
                         .slice(0, 4).map(e => `${e.tagName}.${e.className}`.slice(0, 80)),
          label: label ? label.textContent : '', label_cut: cut(label), value_cut: cut(value),
          panel_width: scroller.getBoundingClientRect().width};
}"""

#: (viewport, file browser open, split into two panels) of each layout checked with the plant section open
LAYOUTS = {"1366x768": ((1366, 768), True, False), "1024x700": ((1024, 700), True, False),
           "1024x700-wide": ((1024, 700), False, False), "split-515": ((1366, 768), True, True)}
SPLIT_PANEL = 515


def _inside(b, v, tol=1.0):
    return bool(b) and b["y"] >= v["y"] - tol and b["y"] + b["h"] <= v["y"] + v["h"] + tol and \
        b["x"] >= v["x"] - tol and b["x"] + b["w"] <= v["x"] + v["w"] + tol


LAYOUT_RESULTS = {}


@pytest.fixture(scope="module")
def layout_report(artifacts):
    yield LAYOUT_RESULTS
    (artifacts / "explorer-layout.json").write_text(json.dumps(LAYOUT_RESULTS, indent=1))
    print("\nchapter/layout: sliders checked | not in view together | panel width | readout shown as")
    for key, r in LAYOUT_RESULTS.items():
        print(f"  {key:32s} {r['rows']:3d} | {len(r['problems']):3d} | {r['panel_width']:5.0f} | {r['readout_kind']}")


@pytest.mark.parametrize("chapter", sorted(CHAPTER_CELLS))
def test_slider_figure_and_readout_in_view_together(chapter, lab, new_page, artifacts, layout_report, tmp_path):
    """With the plant section open, every slider, when scrolled to, is in view with the whole figure and the
    readout (its key-figure line in one column), at 1366x768 and 1024x700 (file browser open; and closed
    at 1024) and in a 515 px split panel; no label or value is cut; nothing scrolls sideways."""
    name = f"layout-{chapter}.ipynb"
    _write_notebook(lab.root, name, CHAPTER_CELLS[chapter])
    (lab.root / "other.txt").write_text("the other panel of the split\n")
    page = new_page(1366, 768, 1)
    s = _open_and_run(page, lab, name, f"layout-{chapter}")
    assert not [c for c in s["cells"] if c["errors"]]
    sess = Session(page, lab, name, tmp_path)
    sess.kernel("ex.accordion.selected_index = len(ex.accordion.children) - 1")   # the plant section open
    page.wait_for_timeout(800)
    problems = []
    for lay_name, ((w, h), browser_open, split) in LAYOUTS.items():
        page.set_viewport_size({"width": w, "height": h})
        page.evaluate("(o) => o ? window.jupyterapp.shell.expandLeft() : window.jupyterapp.shell.collapseLeft()",
                      browser_open)
        if split:
            page.evaluate(JS_FIND + """async (path) => {
              const app = window.jupyterapp, nb = find(path);
              await app.commands.execute('docmanager:open', {path: 'other.txt', options: {mode: 'split-right',
                                                                                      ref: nb.id}});
              app.shell.activateById(nb.id);
            }""", name)
            page.wait_for_timeout(800)
            # the window grows or shrinks by twice the difference, so that the notebook's panel is 515 px wide
            width = page.evaluate(JS_VIEW, 0)["panel_width"]
            page.set_viewport_size({"width": int(round(w + 2 * (SPLIT_PANEL - width))), "height": h})
        page.wait_for_timeout(800)
        n = page.evaluate(JS_VIEW, -1)
        lay_problems, boxes = [], []
        for i in range(n):
            b = page.evaluate(JS_VIEW, i)
            boxes.append(b)
            why = [k for k in ("row", "figure", "readout") if not _inside(b[k], b["view"])]
            if why:
                lay_problems.append(f"{b['label']!r}: {', '.join(why)} out of view")
            if _overlap(b["row"], b["figure"]) > 1.0 or _overlap(b["row"], b["readout"]) > 1.0:
                lay_problems.append(f"{b['label']!r}: covered by the figure or readout")
            if b["label_cut"] or b["value_cut"]:
                lay_problems.append(f"{b['label']!r}: label or value cut")
            if b["sideways"] > 1 or b["page_sideways"] > 1:
                lay_problems.append(f"{b['label']!r}: scrolls sideways ({b['sideways']} px: {b['overflowing']})")
        page.evaluate("() => {" + JS_ROOT + " uuvRoot().scrollIntoView({block: 'start'}); }")
        page.wait_for_timeout(300)
        page.screenshot(path=str(artifacts / f"explorer-layout-{chapter}-{lay_name}.png"))
        LAYOUT_RESULTS[f"{chapter}/{lay_name}"] = {
            "viewport": page.viewport_size, "rows": n, "problems": lay_problems,
            "panel_width": boxes[0]["panel_width"] if boxes else float("nan"),
            "readout_kind": boxes[0]["readout_kind"] if boxes else None, "boxes": boxes[:3]}
        problems += [f"{lay_name}: {p}" for p in lay_problems]
    assert not problems, problems
