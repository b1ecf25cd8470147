import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

import uuvlib as uv

ROOT = Path(__file__).resolve().parents[1]


def _right(name):
    ex = uv.exercises.EXERCISES[name]
    want = ex.value()
    if ex.kind == "symbolic":
        return want
    if ex.kind == "set":
        return sorted(want)
    return want


WRONG = {"number": 123.456, "vector": (9.0, 9.0, 9.0), "set": ["PID"], "symbolic": sp.Symbol("x"), "name": "PID"}


@pytest.mark.parametrize("name", sorted(uv.exercises.EXERCISES))
def test_every_checker_accepts_right_rejects_wrong_and_waits(name):
    ex = uv.exercises.EXERCISES[name]
    assert uv.exercises.check(name, _right(name)).status == "correct"
    wrong = uv.exercises.check(name, WRONG[ex.kind])
    assert wrong.status == "incorrect" and "Hint" in wrong.message
    assert uv.exercises.check(name, ...).status == "unanswered"
    assert uv.exercises.check(name, "not a number {").status == "incorrect"   # never raises


def test_some_expected_answers_are_what_the_notes_derive():
    a, kp = sp.symbols("alpha k_p", positive=True)        # other assumptions than the checker's
    assert uv.exercises.check("pid-gamma", a * kp).correct
    assert uv.exercises.check("pid-gamma", "alpha*k_p").correct
    assert uv.exercises.check("fl-gains", (4.0, 2.8)).correct
    assert uv.exercises.check("model-hold-thrust", -8.984375).correct
    assert uv.exercises.check("mrac-proj-edge", 2 / np.sqrt(1.1)).correct
    assert not uv.exercises.check("mrac-proj-edge", 2 / np.sqrt(1.01)).correct      # the printed threshold (E10)
    assert uv.exercises.check("lqr-bryson-R", 4e-4).correct and not uv.exercises.check("lqr-bryson-R", 0.02).correct
    assert uv.exercises.check("compare-largest-offset", uv.FeedbackLinearization).correct   # a class works too


def test_headless_report_writes_png_and_tables(tmp_path):
    out = tmp_path / "report"
    proc = subprocess.run([sys.executable, "-m", "uuvlib", "--out", str(out)], capture_output=True, text=True,
                          timeout=600, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    png = (out / "comparison.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    width, height = int.from_bytes(png[16:20], "big"), int.from_bytes(png[20:24], "big")
    assert (width, height) == (900, 650)
    rows = list(csv.DictReader(open(out / "metrics.csv")))
    assert [r["controller"] for r in rows] == [C.name for C in uv.CONTROLLERS]
    assert all(np.isfinite(float(r["peak_thrust"])) for r in rows)
    md = (out / "metrics.md").read_text()
    assert md in proc.stdout and md.count("\n") == 8


def test_import_is_light():
    code = "import sys, uuvlib; print(sorted(m for m in ('sympy', 'ipywidgets', 'jupyterlab', 'IPython', 'matplotlib.pyplot') if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_notebooks_are_committed_stripped():
    nbs = sorted((ROOT / "notebooks").glob("*.ipynb"))
    assert len(nbs) >= 8
    for nb in nbs:
        data = json.loads(nb.read_text())
        assert "widgets" not in data.get("metadata", {}), nb.name
        for cell in data["cells"]:
            if cell["cell_type"] == "code":
                assert cell.get("outputs") == [] and cell.get("execution_count") is None, nb.name


def test_notebooks_import_uuvlib_not_repository_paths():
    for nb in sorted((ROOT / "notebooks").glob("*.ipynb")):
        src = "\n".join("".join(c["source"]) for c in json.loads(nb.read_text())["cells"] if c["cell_type"] == "code")
        assert "import uuvlib as uv" in src, nb.name
        assert "sys.path" not in src and "chdir" not in src, nb.name
