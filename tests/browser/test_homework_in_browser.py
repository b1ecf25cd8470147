"""One generated student homework notebook, with the instructor's solution typed in, run in JupyterLab.

The student version of ``homework/source/hw2-backstepping`` is generated with nbgrader in a temporary
directory, its solution cells are filled with the instructor's solution (as a student would type it),
and it is opened in the throwaway JupyterLab of ``conftest.py`` and run top to bottom in headless
Chromium.  Every visible test cell must run without an error output.  Timeouts only stop a hang.
"""

from __future__ import annotations

import json
import shutil
import time
from pathlib import Path

import pytest
from test_notebooks_in_browser import ANSI, JS_FIND  # the chapters' browser test: one copy of each

pytestmark = pytest.mark.browser

REPO = Path(__file__).resolve().parents[2]
ASSIGNMENT = "hw2-backstepping"
RUN_TIMEOUT = 600.0


JS_OPEN = JS_FIND + """
async (path) => {
  const app = window.jupyterapp;
  await app.restored;
  const w = await app.commands.execute('docmanager:open', {path, factory: 'Notebook', kernel: {name: 'python3'}});
  await w.context.ready;
  await w.sessionContext.ready;
  app.shell.activateById(w.id);
  window.__hwRun = null;
}"""

JS_RUN = JS_FIND + """
(path) => {
  const app = window.jupyterapp;
  window.__hwRun = {done: false, error: null};
  app.commands.execute('notebook:run-all-cells').then(
      () => { window.__hwRun.done = true; },
      (e) => { window.__hwRun.done = true; window.__hwRun.error = String(e); });
}"""

JS_STATE = JS_FIND + """
(path) => {
  const w = find(path), nb = w.content;
  const kernel = w.sessionContext.session && w.sessionContext.session.kernel;
  const cells = [];
  nb.widgets.forEach((c, i) => {
    if (c.model.type !== 'code') return;
    const outs = [];
    for (let j = 0; j < c.model.outputs.length; j++) outs.push(c.model.outputs.get(j).toJSON());
    const nbg = c.model.getMetadata('nbgrader') || {};
    cells.push({index: i, grade: !!nbg.grade, grade_id: nbg.grade_id || null, count: c.model.executionCount,
                state: c.model.executionState || null, outputs: outs});
  });
  return {kernel: kernel ? kernel.status : null, run: window.__hwRun, cells};
}"""


def _student_notebook_with_solution(tmp: Path) -> Path:
    """nbgrader's student version of ASSIGNMENT, its solution cells filled with the instructor's code."""
    from nbgrader.apps import NbGraderAPI
    from traitlets.config import Config

    root = tmp / "course"
    shutil.copytree(REPO / "homework", root, ignore=shutil.ignore_patterns(
        "gradebook.db", "release", "submitted", "autograded", "feedback", ".ipynb_checkpoints"))
    cfg = Config()
    cfg.CourseDirectory.root = str(root)
    cfg.CourseDirectory.db_url = f"sqlite:///{root / 'gradebook.db'}"
    cfg.Exchange.root = str(root / "exchange")
    result = NbGraderAPI(config=cfg).generate_assignment(ASSIGNMENT, force=True)
    assert result["success"], result.get("error")
    (src,) = (root / "source" / ASSIGNMENT).glob("*.ipynb")
    rel = root / "release" / ASSIGNMENT / src.name
    gid = lambda c: c.get("metadata", {}).get("nbgrader", {}).get("grade_id")   # noqa: E731
    solutions = {gid(c): "".join(c["source"]) for c in json.loads(src.read_text())["cells"]
                 if c.get("metadata", {}).get("nbgrader", {}).get("solution")}
    nb = json.loads(rel.read_text())
    filled = 0
    for c in nb["cells"]:
        if gid(c) in solutions:
            c["source"] = "\n".join(line for line in solutions[gid(c)].splitlines()
                                    if line.strip() not in ("### BEGIN SOLUTION", "### END SOLUTION"))
            filled += 1
    assert filled >= 3
    assert "HIDDEN TESTS" not in json.dumps(nb)
    out = tmp / f"homework-{src.name}"
    out.write_text(json.dumps(nb))
    return out


def test_student_homework_with_the_solution_passes_its_visible_tests_in_jupyterlab(page, lab, artifacts, tmp_path):
    nb_path = _student_notebook_with_solution(tmp_path)
    name = nb_path.name
    shutil.copy(nb_path, lab.root / name)
    stem = nb_path.stem
    try:
        page.goto(f"{lab.url}/lab/workspaces/{stem}?reset&token={lab.token}")
        page.wait_for_function("() => window.jupyterapp !== undefined", timeout=120_000)
        page.evaluate(JS_OPEN, name)
        deadline = time.monotonic() + RUN_TIMEOUT
        while page.evaluate(JS_STATE, name)["kernel"] != "idle":       # the kernel has started
            if time.monotonic() > deadline:
                pytest.fail(f"timed out after {RUN_TIMEOUT:.0f} s waiting for the kernel", pytrace=False)
            page.wait_for_timeout(500)
        page.evaluate(JS_RUN, name)
        while True:
            state = page.evaluate(JS_STATE, name)
            if state["kernel"] == "dead":
                pytest.fail(f"kernel {state['kernel']}:\n{lab.log_tail()}", pytrace=False)
            busy = any(c["state"] == "running" for c in state["cells"])
            if state["run"] and state["run"]["done"] and state["kernel"] == "idle" and not busy:
                break
            if time.monotonic() > deadline:
                pytest.fail(f"timed out after {RUN_TIMEOUT:.0f} s waiting for {name} to finish", pytrace=False)
            page.wait_for_timeout(1000)
        page.screenshot(path=str(artifacts / f"{stem}-page.png"))
        assert state["run"]["error"] is None, state["run"]["error"]
        not_run = [c["index"] for c in state["cells"] if c["count"] is None]
        assert not not_run, f"cells {not_run} were not executed"
        errors = [(c["grade_id"], o) for c in state["cells"] for o in c["outputs"] if o.get("output_type") == "error"]
        assert not errors, "\n\n".join(f"cell {gid} raised {o['ename']}: {o['evalue']}\n"
                                       + ANSI.sub("", "\n".join(o.get("traceback", [])))[-2000:]
                                       for gid, o in errors)
        tests = [c for c in state["cells"] if c["grade"]]
        assert len(tests) >= 4
        text = "\n".join(o.get("text", "") for c in tests for o in c["outputs"] if o.get("output_type") == "stream")
        assert "visible checks passed" in text and "meets the specification" in text, text
    except BaseException:
        try:
            page.screenshot(path=str(artifacts / f"{stem}-failure.png"))
        except Exception:  # noqa: BLE001 - the page may be gone; the original error matters
            pass
        raise
