"""The headless report, the light import and the committed notebooks (the exercise checks are in test_exercises.py)."""

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np

import uuvlib as uv

ROOT = Path(__file__).resolve().parents[1]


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
