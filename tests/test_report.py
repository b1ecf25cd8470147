"""The headless report (``python -m uuvlib --out DIR``): its figure, table and explanation say what happened.

(tests/test_exercises_and_report.py runs the command end to end and checks the files exist.)
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import uuvlib as uv
from uuvlib import __main__ as report


@pytest.fixture(scope="module")
def scenario():
    truth, results = report.run_scenario()
    return truth, results, report.predicted_offsets(truth, results)


def test_report_title_and_legend_sit_above_the_panels_and_no_curve_crosses_them(scenario):
    truth, results, _ = scenario
    fig = report.comparison_figure(truth, results, 40.0, 1.0)
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    title = fig._suptitle.get_window_extent(renderer)
    legend = fig.legends[0].get_window_extent(renderer)
    for ax in fig.axes:
        box = ax.get_window_extent(renderer)
        assert not box.overlaps(title), "the title overlaps a panel"
        assert not box.overlaps(legend), "the legend overlaps a panel"
        assert ax.get_legend() is None
    assert not title.overlaps(legend)
    assert title.y0 > legend.y1 - 1          # title first, then the legend, then the panels
    assert (int(fig.get_figwidth() * 100), int(fig.get_figheight() * 100)) == (900, 650)


def test_report_title_gives_every_parameter_with_its_unit(scenario):
    truth, results, _ = scenario
    belief_line, truth_line = report.title_lines(truth, 40.0, 1.0)
    for line, p in ((belief_line, uv.VehicleParams()), (truth_line, truth)):
        for unit, value in (("kg", p.m), ("kg/m", p.mu1), ("kg s²/m³", p.mu2), ("N", p.T_max), ("m/s", p.v_c)):
            assert f"{value:.4g} {unit}" in line, (unit, line)
        assert f"α = {p.alpha:.4g}" in line


def test_report_calls_an_offset_an_offset_and_explains_it(scenario):
    truth, results, predicted = scenario
    table = report.markdown_table(results, predicted)
    rows = {r.split("|")[1].strip(): [c.strip() for c in r.split("|")[2:-1]] for r in table.splitlines()[2:]}
    text = report.explanation(truth, results, predicted)
    offsets = [n for n, res in results.items() if res.metrics().state == "offset"]
    assert set(offsets) == {"Backstepping", "Feedback linearization", "Sliding mode"}  # believed v_c = 0, no integrator
    for name in offsets:
        m = results[name].metrics()
        end, settling, overshoot, ess, pred = rows[name][0], rows[name][2], rows[name][3], rows[name][4], rows[name][5]
        assert end == "at rest with an offset" and settling == "did not settle"
        assert float(ess) == pytest.approx(m.steady_state_error, abs=1e-4)
        # an offset is not reported as overshoot: the overshoot beyond the final position is below the
        # 2 % band wherever the run ends at rest without passing its final value
        assert float(overshoot) < 2.0, (name, overshoot)
        # the explanation holds: the simulated offset is the loop's equilibrium, within the 2 % band that
        # "at rest" allows (peak-to-peak over the last quarter below 2 % of the step)
        assert abs(float(pred) - m.steady_state_error) < 0.02, (name, pred, m.steady_state_error)
        assert f"**{name}** comes to rest {m.steady_state_error:+.3f} m" in text
    hold = float(truth.drag(-truth.v_c)) / truth.alpha
    assert f"T* = D(−v_c)/α = {hold:+.2f} N" in text and "no integral action" in text
    for name in ("PID", "LQR", "MRAC"):
        assert rows[name][0] == "settled" and math.isfinite(float(rows[name][2]))
    assert rows["LQR"][5] == "—" and rows["MRAC"][5] == "—"     # not covered by uuvlib.analysis


def test_report_markdown_has_the_table_and_the_reasons(scenario, tmp_path):
    assert report.main(["--out", str(tmp_path)]) == 0
    md = (tmp_path / "report.md").read_text(encoding="utf-8")
    assert (tmp_path / "metrics.md").read_text(encoding="utf-8") in md
    assert "Why Backstepping, Feedback linearization, Sliding mode end with an offset" in md
    rows = (tmp_path / "metrics.csv").read_text(encoding="utf-8").splitlines()
    assert rows[0].endswith("state,settled,predicted_offset")
    fl = next(r for r in rows if r.startswith("Feedback linearization")).split(",")
    assert fl[-3] == "offset" and fl[-2] == "False" and np.isfinite(float(fl[-1]))
