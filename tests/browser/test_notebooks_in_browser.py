"""Every chapter notebook, run top to bottom in JupyterLab in headless Chromium, as a student would.

Per notebook: open it (kernel: this environment's ``python3``), run all cells, wait until the
kernel is idle, then check that

* no cell has an error output (stderr text such as a warning is not an error; cells tagged
  ``raises-exception`` may raise; cells tagged ``skip-execution``/``nbval-skip`` are not run),
* no widget is left at "Loading widget..." and none shows "Error displaying widget",
* every ipympl figure has a drawn canvas; where the notebook uses ``StepExplorer``, sliders,
  a canvas and a metrics readout are rendered,
* for every ``StepExplorer`` on the page: moving its first slider with the keyboard re-simulates,
  i.e. the canvas pixels and the metrics readout (the ``.uuv-readout`` table: rise, end state, ...)
  both change, and no
  exception reaches the kernel's output or the server log meanwhile.

Screenshots go to ``artifacts/browser/<notebook>-explorer<i>-{before,after}.png`` (and
``<notebook>-page.png``, ``<notebook>-failure.png``).  Timeouts are generous limits against
hanging, never performance assertions.
"""

from __future__ import annotations

import hashlib
import io
import re
import time

import pytest
from labtools import wait_for_kernel

pytestmark = pytest.mark.browser

RUN_TIMEOUT = 900.0       # s: whole notebook in the browser (10-15 s measured here)
WIDGET_TIMEOUT = 120.0    # s: widgets rendered after the kernel is idle
UPDATE_TIMEOUT = 120.0    # s: figure and readout updated after a slider move
SKIP_TAGS = ("skip-execution", "nbval-skip")
ANSI = re.compile(r"\x1b\[[0-9;]*[A-Za-z]")
SERVER_LOG_ERRORS = ("Exception in comm_msg", "Exception opening comm", "Exception in comm_close")

# --- JavaScript run in the page (window.jupyterapp exists thanks to --LabApp.expose_app_in_browser)
JS_FIND = """const find = (path) => Array.from(window.jupyterapp.shell.widgets('main'))
                                 .find(w => w.context && w.context.path === path);"""

JS_OPEN = JS_FIND + """
async (path) => {
  const app = window.jupyterapp;
  await app.restored;
  const w = await app.commands.execute('docmanager:open',
                                       {path, factory: 'Notebook', kernel: {name: 'python3'}});
  await w.context.ready;
  await w.sessionContext.ready;
  app.shell.activateById(w.id);
  window.__uuvIopub = [];
  w.sessionContext.iopubMessage.connect((_, msg) => {
    const t = msg.header.msg_type, c = msg.content || {};
    if (t === 'error') window.__uuvIopub.push(`${c.ename}: ${c.evalue}\\n` + (c.traceback || []).join('\\n'));
    if (t === 'stream' && c.name === 'stderr' && /Traceback/.test(c.text)) window.__uuvIopub.push(c.text);
  });
  return w.id;
}"""

JS_RUN = JS_FIND + """
(args) => {
  const app = window.jupyterapp, nb = find(args.path).content;
  const tags = (c) => c.model.getMetadata('tags') || [];
  const skipped = (c) => tags(c).some(t => args.skipTags.includes(t));
  window.__uuvRun = {done: false, error: null, mode: null};
  let run;
  if (!nb.widgets.some(skipped)) {
    window.__uuvRun.mode = 'run-all';
    run = app.commands.execute('notebook:run-all-cells');
  } else {
    // JupyterLab ignores skip-execution: run the other cells one by one, in order
    window.__uuvRun.mode = 'cell-by-cell';
    run = (async () => {
      for (let i = 0; i < nb.widgets.length; i++) {
        const c = nb.widgets[i];
        if (c.model.type !== 'code' || skipped(c)) continue;
        nb.activeCellIndex = i;
        nb.deselectAll();
        const ok = await app.commands.execute('notebook:run-cell');
        if (ok === false && !tags(c).includes('raises-exception')) break;
      }
    })();
  }
  run.then(() => { window.__uuvRun.done = true; },
           (e) => { window.__uuvRun.done = true; window.__uuvRun.error = String(e); });
  return window.__uuvRun.mode;
}"""

JS_STATE = JS_FIND + """
(args) => {
  const w = find(args.path), nb = w.content;
  const kernel = w.sessionContext.session && w.sessionContext.session.kernel;
  const cells = [];
  nb.widgets.forEach((c, i) => {
    if (c.model.type !== 'code') return;
    const errors = [];
    for (let j = 0; j < c.model.outputs.length; j++) {
      const o = c.model.outputs.get(j).toJSON();
      if (o.output_type === 'error')
        errors.push({ename: o.ename, evalue: o.evalue, traceback: (o.traceback || []).join('\\n')});
    }
    cells.push({index: i, tags: c.model.getMetadata('tags') || [],
                empty: c.model.sharedModel.getSource().trim() === '',
                source: c.model.sharedModel.getSource().slice(0, 300),
                count: c.model.executionCount, state: c.model.executionState || null, errors});
  });
  const text = nb.node.innerText;
  return {kernel: kernel ? kernel.status : null, run: window.__uuvRun, cells,
          loading: (text.match(/Loading widget\\.\\.\\./g) || []).length,
          displayErrors: (text.match(/Error displaying widget[^\\n]*/g) || []),
          sliders: nb.node.querySelectorAll('.widget-slider').length,
          figures: nb.node.querySelectorAll('.jupyter-matplotlib').length,
          canvases: Array.from(nb.node.querySelectorAll('.jupyter-matplotlib'))
                         .filter(f => Array.from(f.querySelectorAll('canvas'))
                                           .some(c => c.width > 0 && c.height > 0)).length,
          iopub: window.__uuvIopub || []};
}"""

# A StepExplorer on the page: an output holding sliders, an ipympl canvas and an HTML readout.
JS_MARK_EXPLORERS = JS_FIND + """
(path) => {
  const nb = find(path).content;
  const outs = Array.from(nb.node.querySelectorAll('.jp-OutputArea-output')).filter(o =>
      o.querySelector('.widget-slider') && o.querySelector('.jupyter-matplotlib canvas')
      && o.querySelector('.widget-html'));
  return outs.map((o, i) => {
    o.setAttribute('data-uuv-explorer', String(i));
    const html = Array.from(o.querySelectorAll('.widget-html'));
    const readout = o.querySelector('.uuv-readout') || html.find(h => /\brise\b/.test(h.innerText));
    if (readout) readout.setAttribute('data-uuv-readout', '');
    return {readout: readout ? readout.innerText.trim() : html.map(h => h.innerText.trim()).join(' / ')};
  });
}"""


def _wait(page, predicate, timeout, what, poll=0.5):
    """Poll ``predicate()`` until it returns a truthy value; fail with ``what`` on timeout."""
    deadline = time.monotonic() + timeout
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > deadline:
            pytest.fail(f"timed out after {timeout:.0f} s waiting for {what}", pytrace=False)
        page.wait_for_timeout(poll * 1000)


def _check(ok, message):
    """``assert`` with a readable message and no pytest traceback of this module."""
    if not ok:
        pytest.fail(message, pytrace=False)


def _png_hash(png: bytes) -> str:
    return hashlib.sha256(png).hexdigest()


def _png_is_blank(png: bytes) -> bool:
    from PIL import Image

    im = Image.open(io.BytesIO(png)).convert("RGB")
    lo, hi = zip(*im.getextrema())
    return lo == hi


def _stable_screenshot(locator, what, timeout=WIDGET_TIMEOUT):
    """A screenshot of ``locator`` once it is non-blank and identical on two consecutive shots."""
    deadline = time.monotonic() + timeout
    prev = None
    while True:
        png = locator.screenshot(animations="disabled")
        if prev is not None and png == prev and not _png_is_blank(png):
            return png
        if time.monotonic() > deadline:
            pytest.fail(f"{what}: canvas still blank or changing after {timeout:.0f} s", pytrace=False)
        prev = png
        locator.page.wait_for_timeout(700)


def _save_shot(explorer, canvas_png, path):
    """Save the whole explorer (sliders, figure, readout) if it fits the viewport, else the canvas.

    A taller element would make Playwright resize the viewport for the shot, which makes ipympl
    resize (and redraw) the figure: exactly what the hashes must not see.
    """
    box = explorer.bounding_box()
    if box and box["height"] <= explorer.page.viewport_size["height"]:
        explorer.screenshot(path=str(path), animations="disabled")
    else:
        path.write_bytes(canvas_png)


def _settled(locator):
    """A predicate for _wait: the text of ``locator`` once it is the same on two consecutive polls."""
    last = [None]

    def same_twice():
        text = locator.inner_text().strip()
        done, last[0] = text == last[0], text
        return text if done else None
    return same_twice


def _cell_report(cell) -> str:
    err = cell["errors"][0]
    return (f"cell {cell['index']} raised {err['ename']}: {err['evalue']}\n--- source ---\n{cell['source']}\n"
            f"--- traceback ---\n{ANSI.sub('', err['traceback'])[-3000:]}")


def _server_log_errors(lab, offset: int) -> list[str]:
    text = lab.log_path.read_bytes()[offset:].decode(errors="replace")
    return [line for line in text.splitlines() if any(s in line for s in SERVER_LOG_ERRORS)]


def _exercise_explorer(page, idx, stem, artifacts):
    """Move the first slider of explorer ``idx``; the canvas and the readout must both change."""
    out = page.locator(f'[data-uuv-explorer="{idx}"]')
    canvas = out.locator(".jupyter-matplotlib canvas").first
    readout = out.locator("[data-uuv-readout]").first
    slider = out.locator(".widget-slider").first
    handle = slider.locator(".noUi-handle").first
    value = slider.locator(".widget-readout").first

    canvas.scroll_into_view_if_needed()
    before_png = _stable_screenshot(canvas, f"explorer {idx}")
    _save_shot(out, before_png, artifacts / f"{stem}-explorer{idx}-before.png")
    before_text = readout.inner_text().strip()
    before_value = value.inner_text().strip()

    handle.focus()
    key = "ArrowRight"
    for _ in range(5):
        handle.press(key)
        page.wait_for_timeout(150)
    if value.inner_text().strip() == before_value:   # at the maximum: go the other way
        key = "ArrowLeft"
        for _ in range(10):
            handle.press(key)
            page.wait_for_timeout(150)
    after_value = value.inner_text().strip()
    _check(after_value != before_value, f"explorer {idx}: slider value did not move with {key}")

    _wait(page, lambda: readout.inner_text().strip() != before_text, UPDATE_TIMEOUT,
          f"explorer {idx}: readout to change after the slider moved {before_value} -> {after_value}")
    _wait(page, lambda: canvas.screenshot(animations="disabled") != before_png, UPDATE_TIMEOUT,
          f"explorer {idx}: canvas to change after the slider moved {before_value} -> {after_value}")
    # the last of the key presses may still be on its way: wait for the readout and canvas to settle
    after_text = _wait(page, _settled(readout), UPDATE_TIMEOUT, f"explorer {idx}: readout to settle")
    after_png = _stable_screenshot(canvas, f"explorer {idx} after the move")
    _save_shot(out, after_png, artifacts / f"{stem}-explorer{idx}-after.png")
    _check(_png_hash(after_png) != _png_hash(before_png), f"explorer {idx}: figure did not change")
    _check(after_text != before_text and "rise" in after_text,
           f"explorer {idx}: readout {before_text!r} -> {after_text!r}")
    return {"slider": f"{before_value} -> {after_value}", "readout_before": before_text,
            "readout_after": after_text}


def test_notebook_runs_and_widgets_respond(notebook, page, lab, artifacts):
    """``notebook`` is parametrized over NOTEBOOK_DIR/*.ipynb by conftest.pytest_generate_tests."""
    stem = notebook.stem
    for old in artifacts.glob(f"{stem}-*.png"):
        old.unlink()
    log_offset = lab.log_path.stat().st_size
    source = notebook.read_text()
    t0 = time.monotonic()
    try:
        page.goto(f"{lab.url}/lab/workspaces/{stem}?reset&token={lab.token}")
        page.wait_for_function("() => window.jupyterapp !== undefined", timeout=120_000)
        page.evaluate(JS_OPEN, notebook.name)
        args = {"path": notebook.name, "skipTags": list(SKIP_TAGS)}
        wait_for_kernel(page, JS_STATE, args)
        mode = page.evaluate(JS_RUN, args)

        def finished():
            s = page.evaluate(JS_STATE, args)
            if s["kernel"] in ("dead", "unknown"):
                pytest.fail(f"kernel {s['kernel']}:\n{lab.log_tail()}", pytrace=False)
            running = any(c["state"] == "running" for c in s["cells"])
            return s if (s["run"]["done"] and s["kernel"] == "idle" and not running) else None

        state = _wait(page, finished, RUN_TIMEOUT, f"{notebook.name} to finish ({mode})", poll=1.0)
        print(f"{stem}: cells ran ({mode}) {time.monotonic() - t0:.0f} s after opening")  # information only
        _check(state["run"]["error"] is None, f"running the cells failed: {state['run']['error']}")

        errors = [c for c in state["cells"] if c["errors"] and "raises-exception" not in c["tags"]]
        _check(not errors, "\n\n".join(_cell_report(c) for c in errors))
        not_run = [c["index"] for c in state["cells"]
                   if c["count"] is None and not c["empty"] and not set(c["tags"]) & set(SKIP_TAGS)]
        _check(not not_run, f"code cells {not_run} were not executed")

        # widgets render after the kernel is idle (ipympl asks the kernel for the first frame):
        # wait until nothing is loading, every figure has a drawn canvas and the kernel is idle again
        last = {}

        def widgets_ready():
            last.update(page.evaluate(JS_STATE, args))
            ready = last["loading"] == 0 and last["canvases"] == last["figures"] and last["kernel"] == "idle"
            return last if ready or last["displayErrors"] else None

        try:
            _wait(page, widgets_ready, WIDGET_TIMEOUT, "the widgets to render")
        except pytest.fail.Exception:
            _check(last["loading"] == 0, f"{last['loading']} widget(s) still show 'Loading widget...'")
            _check(last["canvases"] == last["figures"],
                   f"{last['figures'] - last['canvases']} of {last['figures']} ipympl figures have no drawn canvas")
            raise
        state = last
        _check(not state["displayErrors"], f"widgets failed to display: {state['displayErrors']}")
        page.screenshot(path=str(artifacts / f"{stem}-page.png"))

        explorers = page.evaluate(JS_MARK_EXPLORERS, notebook.name)
        live = [i for i, e in enumerate(explorers) if "rise" in e["readout"]]
        if "StepExplorer" in source:
            _check(state["sliders"] > 0, "no slider (.widget-slider) rendered")
            _check(state["canvases"] > 0, "no live figure (.jupyter-matplotlib canvas) rendered")
            _check(live, f"no StepExplorer shows its metrics readout; explorers found: {len(explorers)}, "
                         f"readouts: {[e['readout'] for e in explorers]}")
        page.evaluate("() => { window.__uuvIopub = []; }")
        for i in live:
            info = _exercise_explorer(page, i, stem, artifacts)
            print(f"{stem} explorer {i}: slider {info['slider']}\n  before: {info['readout_before']}"
                  f"\n  after:  {info['readout_after']}")
        if live:
            page.wait_for_timeout(1000)  # let a late traceback from the last callback arrive
        iopub = page.evaluate("() => window.__uuvIopub")
        _check(not iopub, f"{len(iopub)} error(s) from the kernel while moving sliders; the first:\n"
                          + (ANSI.sub("", iopub[0])[-3000:] if iopub else ""))
        log_errors = _server_log_errors(lab, log_offset)
        _check(not log_errors, "widget callback errors in the server log:\n" + "\n".join(log_errors))
    except BaseException:
        if page.js_errors:
            print(f"uncaught JavaScript errors in the page ({len(page.js_errors)}):", *page.js_errors[:10], sep="\n  ")
        try:
            page.screenshot(path=str(artifacts / f"{stem}-failure.png"))
        except Exception:  # noqa: BLE001 - the page may be gone; the original error matters
            pass
        raise
