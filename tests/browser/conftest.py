"""Fixtures for the end-to-end notebook tests: a throwaway JupyterLab server and headless Chromium.

The server is started from the interpreter that runs pytest (``sys.executable -m jupyter lab``),
on 127.0.0.1 with a free port and a random token, serving a *copy* of the notebooks, with its
settings, workspaces, runtime, config and data directories in a temporary directory.  The browser
is Debian's Chromium (``apt-get install chromium``) driven by Playwright; Playwright's own browser
download is never used.

Environment
-----------
UUVLIB_NOTEBOOK_DIR      notebooks to test (default: the repository's ``notebooks/``)
UUVLIB_REQUIRE_BROWSER   ``1``: a missing Chromium or Playwright is a failure, not a skip (CI)
UUVLIB_CHROMIUM          the Chromium binary (default: Debian's ``/usr/bin/chromium``)
"""

from __future__ import annotations

import importlib.util
import json
import os
import secrets
import shutil
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request
from dataclasses import dataclass
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
NOTEBOOK_DIR = Path(os.environ.get("UUVLIB_NOTEBOOK_DIR") or REPO / "notebooks")
ARTIFACTS = REPO / "artifacts" / "browser"
CHROMIUM = Path(os.environ.get("UUVLIB_CHROMIUM") or "/usr/bin/chromium")
CHROMIUM_ARGS = [
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
    "--no-proxy-server",        # only 127.0.0.1 is visited; an http_proxy in the environment must not matter
    "--disable-dev-shm-usage",  # small /dev/shm in containers
]
SERVER_START_TIMEOUT = 180.0  # s; only a limit to avoid hanging, never asserted on

#: User settings of the throwaway JupyterLab: no news / update pop-ups, every cell attached to the
#: DOM (the default windowing detaches or hides cells outside the viewport, so their widgets would
#: not render), no autosave (nothing written back), kernels shut down when a notebook closes.
LAB_SETTINGS = {
    "@jupyterlab/apputils-extension/notification": {"fetchNews": "false", "checkForUpdates": False},
    "@jupyterlab/notebook-extension/tracker": {"windowingMode": "none", "kernelShutdown": True},
    "@jupyterlab/docmanager-extension/plugin": {"autosave": False},
}


def _missing_browser(reason: str, fix: str = "apt-get install chromium"):
    """Skip, or fail when UUVLIB_REQUIRE_BROWSER=1 (CI must not silently skip the browser tests)."""
    msg = f"{reason}; install it with `{fix}` (Debian) to run the browser tests"
    if os.environ.get("UUVLIB_REQUIRE_BROWSER") == "1":
        pytest.fail(f"{msg} (UUVLIB_REQUIRE_BROWSER=1)", pytrace=False)
    pytest.skip(msg)


def notebook_paths():
    """The notebooks to test, sorted."""
    return sorted(p for p in NOTEBOOK_DIR.glob("*.ipynb") if not p.name.startswith("."))


#: pytest-timeout limit per browser test, s: a hung kernel or page fails that test with "Timeout" and
#: the suite goes on (CI has 90 minutes for everything). A guard against hanging, not a performance
#: assertion: a chapter takes 10-60 s here. A test may set its own ``@pytest.mark.timeout``.
BROWSER_TEST_TIMEOUT = 300


def pytest_collection_modifyitems(config, items):
    if not config.pluginmanager.hasplugin("timeout"):
        return
    for item in items:
        if item.get_closest_marker("browser") and item.get_closest_marker("timeout") is None:
            item.add_marker(pytest.mark.timeout(BROWSER_TEST_TIMEOUT, method="signal"))


def pytest_generate_tests(metafunc):
    if "notebook" in metafunc.fixturenames:
        metafunc.parametrize("notebook", notebook_paths(), ids=lambda p: p.stem)


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


# urllib honours http_proxy and friends; talking to 127.0.0.1 must not go through a proxy
_OPENER = urllib.request.build_opener(urllib.request.ProxyHandler({}))


@dataclass
class Lab:
    """A running JupyterLab: ``url`` (no trailing slash), ``token``, ``root`` (the copied notebooks)."""

    url: str
    token: str
    root: Path
    log_path: Path
    proc: subprocess.Popen

    def api(self, path: str, method: str = "GET"):
        req = urllib.request.Request(f"{self.url}/api/{path}", method=method,
                                     headers={"Authorization": f"token {self.token}"})
        with _OPENER.open(req, timeout=30) as r:
            body = r.read()
        return json.loads(body) if body else None

    def log_tail(self, n=60) -> str:
        try:
            return "\n".join(self.log_path.read_text(errors="replace").splitlines()[-n:])
        except OSError:
            return "(no server log)"

    def shutdown_kernels(self):
        """Shut down every kernel (between notebooks; the machine has two cores)."""
        for k in self.api("kernels") or []:
            try:
                self.api(f"kernels/{k['id']}", method="DELETE")
            except urllib.error.URLError:
                pass


def _die_with_parent():  # pragma: no cover - runs in the child between fork and exec
    """Linux: SIGTERM the server when pytest dies, even by SIGKILL (no orphaned server or kernels)."""
    try:
        import ctypes
        import signal

        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG = 1
    except (OSError, AttributeError):
        pass


@pytest.fixture(scope="session")
def chromium() -> Path:
    """The Chromium binary; skip (or fail, with UUVLIB_REQUIRE_BROWSER=1) before anything starts."""
    if not CHROMIUM.exists():
        _missing_browser(f"Chromium not found at {CHROMIUM}")
    if importlib.util.find_spec("playwright") is None:
        _missing_browser("the Python package playwright is not installed", fix="pip install -e '.[dev]'")
    return CHROMIUM


@pytest.fixture(scope="session")
def lab(chromium, tmp_path_factory):
    """JupyterLab serving a copy of NOTEBOOK_DIR; stopped at the end whatever happens."""
    base = tmp_path_factory.mktemp("jupyterlab")
    root = base / "notebooks"
    shutil.copytree(NOTEBOOK_DIR, root, ignore=shutil.ignore_patterns(".ipynb_checkpoints", "__pycache__"))
    dirs = {name: base / name for name in ("settings", "workspaces", "runtime", "config", "data", "ipython")}
    for d in dirs.values():
        d.mkdir()
    for plugin, values in LAB_SETTINGS.items():
        f = dirs["settings"] / f"{plugin}.jupyterlab-settings"
        f.parent.mkdir(parents=True, exist_ok=True)
        f.write_text(json.dumps(values, indent=2))
    env = dict(os.environ,
               JUPYTERLAB_SETTINGS_DIR=str(dirs["settings"]),
               JUPYTERLAB_WORKSPACES_DIR=str(dirs["workspaces"]),
               JUPYTER_RUNTIME_DIR=str(dirs["runtime"]),
               JUPYTER_CONFIG_DIR=str(dirs["config"]),   # ignore ~/.jupyter
               JUPYTER_DATA_DIR=str(dirs["data"]),       # ignore ~/.local/share/jupyter (user kernelspecs)
               IPYTHONDIR=str(dirs["ipython"]),          # ignore the user's IPython profile
               PYTHONUNBUFFERED="1",
               # this environment's executables first (kernelspecs that say "python", "jupyter")
               PATH=os.pathsep.join([str(Path(sys.executable).parent), os.environ.get("PATH", "")]))
    env.pop("JUPYTER_TOKEN", None)
    token = secrets.token_hex(24)
    port = _free_port()
    cmd = [sys.executable, "-m", "jupyter", "lab",
           "--no-browser", "--allow-root",
           "--ServerApp.ip=127.0.0.1", f"--ServerApp.port={port}", "--ServerApp.port_retries=0",
           f"--ServerApp.root_dir={root}", f"--IdentityProvider.token={token}",
           "--LabApp.expose_app_in_browser=True",
           "--LabApp.check_for_updates_class=jupyterlab.NeverCheckForUpdate",
           # the course's settings, as README's launch command gives them (jupyter/lab-settings: widget
           # comms not on kernel subshells, no news); the command line above overrides its root_dir
           f"--config={REPO / 'jupyter' / 'jupyter_lab_config.py'}"]
    log_path = base / "jupyterlab.log"
    log = open(log_path, "wb")
    # same process group as pytest, so that a CI timeout killing the group also stops the server
    proc = subprocess.Popen(cmd, cwd=root, env=env, stdout=log, stderr=subprocess.STDOUT,
                            stdin=subprocess.DEVNULL,
                            preexec_fn=_die_with_parent if sys.platform.startswith("linux") else None)
    server = Lab(url=f"http://127.0.0.1:{port}", token=token, root=root, log_path=log_path, proc=proc)
    try:
        deadline = time.monotonic() + SERVER_START_TIMEOUT
        while True:
            if proc.poll() is not None:
                raise RuntimeError(f"JupyterLab exited with {proc.returncode}:\n{server.log_tail()}")
            try:
                server.api("status")
                break
            except (urllib.error.URLError, ConnectionError, OSError):
                if time.monotonic() > deadline:
                    raise RuntimeError(f"JupyterLab did not answer on {server.url} within "
                                       f"{SERVER_START_TIMEOUT:.0f} s:\n{server.log_tail()}") from None
                time.sleep(0.5)
        yield server
    finally:
        try:
            if proc.poll() is None:
                try:
                    server.shutdown_kernels()
                except Exception:  # noqa: BLE001 - best effort; the process is stopped below anyway
                    pass
            proc.terminate()
            try:
                proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout=20)
        finally:
            log.close()


@pytest.fixture(scope="session")
def browser(chromium):
    """Headless Debian Chromium driven by Playwright (its own browser download is never used)."""
    from playwright.sync_api import sync_playwright

    pw = sync_playwright().start()
    try:
        # launch() gives Chromium a fresh, temporary --user-data-dir of its own
        b = pw.chromium.launch(executable_path=str(chromium), headless=True, args=CHROMIUM_ARGS)
        try:
            yield b
        finally:
            b.close()
    finally:
        pw.stop()


@pytest.fixture
def page(lab, browser):   # lab first: the server is forked before Playwright starts its threads
    """A fresh browser context and page per notebook; kernels are shut down afterwards."""
    context = browser.new_context(viewport={"width": 1400, "height": 1400}, device_scale_factor=1)
    context.set_default_timeout(60_000)
    pg = context.new_page()
    pg.js_errors = []   # uncaught exceptions in the page; reported by the test, not asserted on
    pg.on("pageerror", lambda exc: pg.js_errors.append(str(exc)))
    try:
        yield pg
    finally:
        context.close()
        lab.shutdown_kernels()


@pytest.fixture
def new_page(lab, browser):
    """A factory ``new_page(width=1400, height=1400, device_scale_factor=1)``: a fresh context and page;
    every context is closed and the kernels shut down afterwards."""
    contexts = []

    def make(width=1400, height=1400, device_scale_factor=1):
        context = browser.new_context(viewport={"width": width, "height": height},
                                      device_scale_factor=device_scale_factor)
        context.set_default_timeout(60_000)
        contexts.append(context)
        pg = context.new_page()
        pg.js_errors = []
        pg.on("pageerror", lambda exc: pg.js_errors.append(str(exc)))
        return pg
    try:
        yield make
    finally:
        for c in contexts:
            c.close()
        lab.shutdown_kernels()


@pytest.fixture(scope="session")
def artifacts() -> Path:
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    return ARTIFACTS
