"""The course as README's launch command opens it, in a fresh install: no user settings at all.

``jupyter lab --allow-root --config=jupyter/jupyter_lab_config.py`` is started on a copy of the
course (notebooks/, ERRATA.md, jupyter/, homework/) with empty settings, workspaces and config
directories, then in headless Chromium:

* the base URL opens chapter 0;
* no news pop-up appears, and the course's settings are JupyterLab's defaults there;
* every chapter opens with its kernel and is not marked modified (JupyterLab writes the kernel's
  ``language_info`` into the notebook; the chapters carry it, so nothing changes -- unless the
  kernel's Python version differs from the one recorded, the one difference that is expected);
* a link from a chapter to ``../ERRATA.md#E3`` opens ERRATA.md rendered, scrolled to E3.
"""

from __future__ import annotations

import json
import os
import secrets
import shutil
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest

pytestmark = pytest.mark.browser

REPO = Path(__file__).resolve().parents[2]
CHAPTERS = sorted((REPO / "notebooks").glob("*.ipynb"))
START_TIMEOUT = 180.0     # s: server answering; a limit against hanging only
_OPENER = urllib.request.build_opener(urllib.request.ProxyHandler({}))

JS_STATE = """async () => {
  const app = window.jupyterapp;
  await app.restored;
  const w = app.shell.currentWidget;
  const toasts = Array.from(document.querySelectorAll('.Toastify__toast')).map(t => t.innerText);
  const reg = app.serviceManager.settings;
  const notif = await reg.fetch('@jupyterlab/apputils-extension:notification');
  const kern = await reg.fetch('@jupyterlab/apputils-extension:kernels-settings');
  return {current: w && w.context ? w.context.path : null, toasts,
          fetchNews: notif.schema.properties.fetchNews.default,
          comms: kern.schema.properties.commsOverSubshells.default};
}"""

JS_OPEN = """async (path) => {
  const app = window.jupyterapp;
  const w = await app.commands.execute('docmanager:open', {path, factory: 'Notebook', kernel: {name: 'python3'}});
  await w.context.ready;
  await w.sessionContext.ready;
  const idle = () => w.sessionContext.session && w.sessionContext.session.kernel
                     && w.sessionContext.session.kernel.status === 'idle';
  for (let i = 0; i < 600 && !idle(); i++) await new Promise(r => setTimeout(r, 200));
  const kernel = w.sessionContext.session.kernel;
  const info = await kernel.info;
  await new Promise(r => setTimeout(r, 2000));   // JupyterLab updates the metadata after kernel_info
  return {idle: idle(), dirty: w.context.model.dirty, id: w.id,
          kernelLanguageInfo: info.language_info, metadata: w.context.model.toJSON().metadata};
}"""

JS_CLOSE = """async (id) => {
  const w = Array.from(window.jupyterapp.shell.widgets('main')).find(w => w.id === id);
  await w.sessionContext.shutdown();
  w.dispose();
}"""

JS_CLICK_ERRATA = """async (args) => {
  const app = window.jupyterapp;
  const w = Array.from(app.shell.widgets('main')).find(w => w.context && w.context.path === args.path);
  app.shell.activateById(w.id);
  await new Promise(r => setTimeout(r, 500));
  const a = Array.from(w.content.node.querySelectorAll('.jp-RenderedMarkdown a'))
                 .find(a => (a.getAttribute('href') || '').split('?')[0].endsWith('ERRATA.md')
                            && (a.getAttribute('href') || '').endsWith('#' + args.entry));
  if (!a) return {found: false};
  a.scrollIntoView();
  a.click();
  for (let i = 0; i < 100; i++) {
    const cur = app.shell.currentWidget;
    if (cur && cur.context && cur.context.path === 'ERRATA.md' && cur.node.querySelector('.jp-RenderedMarkdown h2')) break;
    await new Promise(r => setTimeout(r, 200));
  }
  await new Promise(r => setTimeout(r, 1500));   // the scroll to the fragment
  const cur = app.shell.currentWidget;
  const h = cur.node.querySelector(`[data-jupyter-id="${args.entry}"]`);
  const box = h ? h.getBoundingClientRect() : null;
  return {found: true, path: cur.context ? cur.context.path : null,
          rendered: !!cur.node.querySelector('.jp-RenderedMarkdown'),
          headingTop: box ? box.top : null, viewport: window.innerHeight};
}"""


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def course_lab(chromium, tmp_path_factory):
    """README's launch command on a copy of the course, with nothing of the user's configuration."""
    base = tmp_path_factory.mktemp("course-lab")
    course = base / "course"
    course.mkdir()
    ignore = shutil.ignore_patterns(".ipynb_checkpoints", "__pycache__")
    for name in ("notebooks", "jupyter", "homework"):
        if (REPO / name).is_dir():
            shutil.copytree(REPO / name, course / name, ignore=ignore)
    shutil.copy2(REPO / "ERRATA.md", course / "ERRATA.md")
    env = dict(os.environ, PYTHONUNBUFFERED="1",
               PATH=os.pathsep.join([str(Path(sys.executable).parent), os.environ.get("PATH", "")]))
    for var, name in (("JUPYTERLAB_SETTINGS_DIR", "settings"), ("JUPYTERLAB_WORKSPACES_DIR", "workspaces"),
                      ("JUPYTER_RUNTIME_DIR", "runtime"), ("JUPYTER_CONFIG_DIR", "config"),
                      ("JUPYTER_DATA_DIR", "data"), ("IPYTHONDIR", "ipython")):
        (base / name).mkdir()
        env[var] = str(base / name)
    env.pop("JUPYTER_TOKEN", None)
    token, port = secrets.token_hex(16), _free_port()
    cmd = [sys.executable, "-m", "jupyter", "lab", "--allow-root", "--config=jupyter/jupyter_lab_config.py",
           # the test's own: no browser of the server's, a private port and token
           "--no-browser", "--ServerApp.ip=127.0.0.1", f"--ServerApp.port={port}", "--ServerApp.port_retries=0",
           f"--IdentityProvider.token={token}", "--LabApp.expose_app_in_browser=True"]
    log_path = base / "jupyterlab.log"
    with open(log_path, "wb") as log:
        proc = subprocess.Popen(cmd, cwd=course, env=env, stdout=log, stderr=subprocess.STDOUT,
                                stdin=subprocess.DEVNULL)
    url = f"http://127.0.0.1:{port}"

    def api(path, method="GET"):
        req = urllib.request.Request(f"{url}/api/{path}", method=method, headers={"Authorization": f"token {token}"})
        with _OPENER.open(req, timeout=30) as r:
            body = r.read()
        return json.loads(body) if body else None

    try:
        deadline = time.monotonic() + START_TIMEOUT
        while True:
            if proc.poll() is not None:
                pytest.fail(f"jupyter lab exited with {proc.returncode}:\n{log_path.read_text()[-3000:]}")
            try:
                api("status")
                break
            except OSError:
                if time.monotonic() > deadline:
                    pytest.fail(f"jupyter lab did not answer within {START_TIMEOUT:.0f} s:\n"
                                f"{log_path.read_text()[-3000:]}")
                time.sleep(0.5)
        yield {"url": url, "token": token, "api": api, "log": log_path}
    finally:
        try:
            for k in api("kernels") or []:
                api(f"kernels/{k['id']}", method="DELETE")
        except OSError:
            pass
        proc.terminate()
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=20)


@pytest.fixture
def course_page(course_lab, browser):
    context = browser.new_context(viewport={"width": 1400, "height": 1000})
    context.set_default_timeout(60_000)
    page = context.new_page()
    try:
        yield page
    finally:
        context.close()


def test_course_opens_on_chapter_0_without_news_popup(course_lab, course_page):
    page = course_page
    page.goto(f"{course_lab['url']}/?token={course_lab['token']}")      # what the launch command opens
    page.wait_for_function("() => window.jupyterapp !== undefined", timeout=120_000)
    page.wait_for_function("() => window.jupyterapp.shell.currentWidget && window.jupyterapp.shell.currentWidget.context",
                           timeout=120_000)
    page.wait_for_timeout(5000)      # the news prompt, when enabled, shows a few seconds after start
    state = page.evaluate(JS_STATE)
    assert state["current"] == "notebooks/00-model.ipynb", state
    assert state["fetchNews"] == "false" and state["comms"] == "disabled", state
    assert not [t for t in state["toasts"] if "news" in t.lower()], state["toasts"]
    assert "Jupyter news" not in page.inner_text("body")


def test_chapters_open_unmodified_and_errata_links_scroll_to_the_entry(course_lab, course_page):
    page = course_page
    page.goto(f"{course_lab['url']}/lab?token={course_lab['token']}")
    page.wait_for_function("() => window.jupyterapp !== undefined", timeout=120_000)
    page.evaluate("async () => { await window.jupyterapp.restored; }")
    problems = []
    for nb in CHAPTERS:
        path = f"notebooks/{nb.name}"
        t0 = time.monotonic()
        r = page.evaluate(JS_OPEN, path)
        print(f"{nb.name}: opened, kernel idle after {time.monotonic() - t0:.1f} s, dirty={r['dirty']}")
        assert r["idle"], f"{nb.name}: the kernel did not become idle"
        stored = json.loads(nb.read_text(encoding="utf-8"))["metadata"]
        same_python = stored.get("language_info", {}).get("version") == r["kernelLanguageInfo"].get("version")
        if same_python and r["dirty"]:
            problems.append(f"{nb.name}: marked modified right after opening; metadata now {r['metadata']}, "
                            f"stored {stored}")
        if not same_python:
            # the one expected change: JupyterLab records this kernel's Python version
            expect = json.loads(json.dumps(stored))
            expect["language_info"]["version"] = r["kernelLanguageInfo"]["version"]
            if r["metadata"] != expect:
                problems.append(f"{nb.name}: metadata changed beyond language_info.version: {r['metadata']}")
        page.evaluate(JS_CLOSE, r["id"])      # no dialog: shut the kernel down, dispose of the tab
    assert not problems, "\n".join(problems)

    # a chapter's link into the errata
    r = page.evaluate(JS_OPEN, "notebooks/01-pid.ipynb")
    click = page.evaluate(JS_CLICK_ERRATA, {"path": "notebooks/01-pid.ipynb", "entry": "E3"})
    assert click["found"], "chapter 1 has no rendered link to ../ERRATA.md#E3"
    assert click["path"] == "ERRATA.md" and click["rendered"], click
    assert click["headingTop"] is not None and 0 <= click["headingTop"] < click["viewport"] / 2, \
        f"ERRATA.md opened but not scrolled to E3: {click}"
