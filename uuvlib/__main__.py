"""Headless report: ``python -m uuvlib --out DIR``.

Runs the six controllers on the default scenario -- every controller believes the nominal
vehicle (the notes' values, no current); the true vehicle is off by up to +-20 % (spread 0.2,
seed 1) and sits in a 0.5 m/s current; a 1 m step for 40 s -- and writes to DIR

* ``comparison.png``: position, velocity and thrust of the six runs, the scenario (with units)
  above the panels;
* ``metrics.md``: the table (also printed), ``metrics.csv``: the same numbers in full precision;
* ``report.md``: the table, what each column means, and why the runs that do not settle do not.

Overshoot is measured against the value a run ends at (``uuvlib.metrics``): a run that comes to
rest away from the reference has an *offset*, reported as ``e_ss``, not as overshoot. For the
controllers that ``uuvlib.analysis`` covers (PID, backstepping, feedback linearization, sliding
mode) the table also gives the offset predicted from the loop's equilibrium.
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import sys
from pathlib import Path

COLUMNS = ("rise_time", "settling_time", "overshoot", "steady_state_error", "peak_thrust",
           "thrust_effort", "saturated_time")
HEADER = ("controller", "end of the run", "rise [s]", "settling 2 % [s]", "overshoot beyond the final value [%]",
          "e_ss = p − r at 40 s [m]", "predicted offset [m]", "peak |T| [N]", "∫|T|dt [N s]", "saturated [s]")
CSV_EXTRA = ("state", "settled", "predicted_offset")
#: The files the report writes into --out.
OUTPUTS = ("comparison.png", "metrics.md", "report.md", "metrics.csv")
UNITS = {"m": "kg", "mu1": "kg/m", "mu2": "kg s²/m³", "alpha": "", "T_max": "N", "v_c": "m/s"}
SYMBOLS = {"m": "m", "mu1": "μ₁", "mu2": "μ₂", "alpha": "α", "T_max": "T_max", "v_c": "v_c"}


def run_scenario(t_final=40.0, step=1.0, seed=1, v_c=0.5):
    import uuvlib as uv

    belief = uv.VehicleParams()
    truth = uv.VehicleParams(v_c=v_c).perturbed(0.2, seed=seed)
    results = {C.name: uv.simulate(C(belief), truth, step, t_final=t_final) for C in uv.CONTROLLERS}
    return truth, results


def predicted_offsets(truth, results, step=1.0):
    """``{name: e*}`` (m) from ``uuvlib.analysis.steady_state_error`` (NaN: no stable equilibrium; None: not covered)."""
    import uuvlib as uv
    from uuvlib import analysis

    out = {}
    for C in uv.CONTROLLERS:
        if C.name not in results:
            continue
        if isinstance(C(uv.VehicleParams()), analysis.SUPPORTED):
            out[C.name] = float(analysis.steady_state_error(C(uv.VehicleParams()), truth))
        else:
            out[C.name] = None
    return out


def _params_text(p) -> str:
    return ", ".join(f"{SYMBOLS[k]} = {getattr(p, k):.4g}{(' ' + UNITS[k]) if UNITS[k] else ''}" for k in UNITS)


def title_lines(truth, t_final, step):
    import uuvlib as uv

    return (f"Six controllers, {step:g} m step, {t_final:g} s. They believe the nominal vehicle: "
            f"{_params_text(uv.VehicleParams())}",
            f"The true vehicle (±20 %, seed 1): {_params_text(truth)}")


def _cell(x, fmt):
    if x is None:
        return "—"
    return "—" if not math.isfinite(x) else format(x, fmt)


def markdown_table(results, predicted=None, t_final=40.0) -> str:
    predicted = predicted or {}
    header = list(HEADER)
    header[5] = f"e_ss = p − r at {t_final:g} s [m]"
    rows = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for name, res in results.items():
        m = res.metrics()
        end = {"settled": "settled", "offset": "at rest with an offset", "limit cycle": "limit cycle",
               "moving": "still moving"}[m.state]
        cells = [end, _cell(m.rise_time, ".2f"),
                 f"{m.settling_time:.2f}" if m.settled else "did not settle",
                 _cell(m.overshoot, ".2f"), _cell(m.steady_state_error, "+.4f"),
                 _cell(predicted.get(name), "+.4f"), _cell(m.peak_thrust, ".2f"), _cell(m.thrust_effort, ".2f"),
                 _cell(m.saturated_time, ".2f")]
        rows.append("| " + " | ".join([name] + cells) + " |")
    return "\n".join(rows) + "\n"


def explanation(truth, results, predicted) -> str:
    """Why each run that did not settle did not (Markdown), from the runs and the equilibrium analysis."""
    import uuvlib as uv

    belief = uv.VehicleParams()
    lines, offsets = [], []
    for name, res in results.items():
        m = res.metrics()
        if m.settled:
            continue
        pred = predicted.get(name)
        if m.state == "offset":
            offsets.append(name)
            lines.append(f"- **{name}** comes to rest {m.steady_state_error:+.3f} m from the reference"
                         + (f" (the loop's equilibrium predicts {pred:+.3f} m)." if pred is not None
                            and math.isfinite(pred) else "."))
        elif m.state == "limit cycle":
            lines.append(f"- **{name}** ends on a limit cycle (peak-to-peak {m.peak_to_peak:.3g} m over the last "
                         f"quarter): there is no steady state, so neither e_ss nor overshoot is reported.")
        else:
            lines.append(f"- **{name}** is still moving at the end (peak-to-peak {m.peak_to_peak:.3g} m over the "
                         f"last quarter): run longer (`--t-final`) before reading a steady state.")
    if not lines:
        return "Every run settled within 2 % of the step.\n"
    text = "Runs that did not settle within 2 % of the step:\n\n" + "\n".join(lines) + "\n"
    if offsets:
        hold = float(truth.drag(-truth.v_c)) / truth.alpha
        text += (f"\nWhy {', '.join(offsets)} end with an offset: their laws use the current they believe, "
                 f"v̂_c = {belief.v_c:g} m/s, and have no integral action. At rest the true vehicle moves through "
                 f"the water at v = −v_c = {-truth.v_c:g} m/s, and holding it there against the drag takes a "
                 f"thrust T* = D(−v_c)/α = {hold:+.2f} N, which their feedback gives only at a nonzero position "
                 f"error e*. The run ends there: this is an offset, not an overshoot (the overshoot column is "
                 f"measured beyond the final position). PID and LQR integrate the error and MRAC adapts its "
                 f"parameters; of those, {', '.join(n for n in ('PID', 'LQR', 'MRAC') if n in results and results[n].metrics().settled) or 'none'} settled here.\n")
    return text


def report_markdown(truth, results, predicted, t_final, step) -> str:
    a, b = title_lines(truth, t_final, step)
    return "\n".join([
        "# uuvlib headless report", "", a + ".", "", b + ".", "",
        markdown_table(results, predicted, t_final),
        "Columns: *rise* 10–90 % of the step; *settling* when |p − r| stays within 2 % of the step; "
        "*overshoot* beyond the value the run ends at (the reference when settled, the final position "
        "when at rest with an offset; see `uuvlib.metrics`); *e_ss* the position error at the final "
        "time; *predicted offset* the equilibrium error from `uuvlib.analysis.steady_state_error` "
        "(— where it does not apply: LQR and MRAC are not covered); thrust in N.", "",
        explanation(truth, results, predicted)])


def comparison_figure(truth, results, t_final, step):
    """The six runs, with the scenario in a title above the panels (never over a curve)."""
    from . import plotting

    fig = plotting.compare_figure(results)
    a, b = title_lines(truth, t_final, step)
    fig.suptitle(a + "\n" + b, fontsize=8, y=0.99, va="top")
    # one legend row between the title and the panels, so that neither covers a curve
    top = fig.axes[0]
    handles, labels = top.get_legend_handles_labels()
    if top.get_legend() is not None:
        top.get_legend().remove()
    fig.tight_layout()
    fig.legend(handles, labels, loc="upper center", ncol=len(labels), fontsize=8, frameon=False,
               bbox_to_anchor=(0.5, 0.935))
    fig.subplots_adjust(top=0.88)
    return fig


def _write(path: Path, data: bytes):
    """Write ``data`` to ``path`` without following a symlink (one planted in DIR is refused, not followed)."""
    flags = os.O_WRONLY | os.O_CREAT | os.O_TRUNC | getattr(os, "O_NOFOLLOW", 0)
    try:
        fd = os.open(path, flags, 0o644)
    except OSError as exc:
        if path.is_symlink():
            raise OSError(f"{path} is a symbolic link; the report does not write through links (remove it)") from None
        raise OSError(f"cannot write {path}: {exc.strerror}") from None
    with os.fdopen(fd, "wb") as fh:
        fh.write(data)


def _output_dir(parser, name):
    """The output directory, created if missing and checked to be writable before anything is simulated."""
    out = Path(name)
    if out.exists() and not out.is_dir():
        parser.error(f"--out must be a directory; {out} exists and is not one")
    links = [f for f in OUTPUTS if (out / f).is_symlink()]
    if links:
        parser.error(f"--out {out}: {', '.join(links)} is a symbolic link; the report does not write through links "
                     "(remove it, or choose another directory)")
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / f".uuvlib-write-test-{os.getpid()}"
        _write(probe, b"")
        probe.unlink()
    except OSError as exc:
        parser.error(f"--out {out}: cannot write there ({getattr(exc, 'strerror', None) or exc})")
    return out


def main(argv=None):
    parser = argparse.ArgumentParser(prog="python -m uuvlib", description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True, help="output directory (created if missing)")
    parser.add_argument("--t-final", type=float, default=40.0, help="simulated time, s, in [0.01, 1e5] (default 40)")
    parser.add_argument("--step", type=float, default=1.0, help="step size, m, in [-1000, 1000] (default 1)")
    args = parser.parse_args(argv)
    # check the arguments and the directory first: a bad value must not cost six simulations
    if not (math.isfinite(args.t_final) and 0.01 <= args.t_final <= 1e5):
        parser.error(f"--t-final must be a number of seconds in [0.01, 1e5]; got {args.t_final}")
    if abs(round(args.t_final / 0.01) * 0.01 - args.t_final) > 1e-9 * args.t_final:
        parser.error(f"--t-final must be a whole number of sample periods (0.01 s); got {args.t_final}")
    if not (math.isfinite(args.step) and abs(args.step) <= 1000.0):
        parser.error(f"--step must be a number of metres in [-1000, 1000]; got {args.step}")
    out = _output_dir(parser, args.out)

    import io

    import matplotlib

    matplotlib.use("Agg")
    import uuvlib as uv

    try:
        truth, results = run_scenario(args.t_final, args.step)
    except (ValueError, MemoryError, uv.SimulationDiverged) as exc:
        parser.error(f"the scenario could not be simulated: {exc}")
    predicted = predicted_offsets(truth, results, args.step)
    fig = comparison_figure(truth, results, args.t_final, args.step)
    png = io.BytesIO()
    fig.savefig(png, format="png", dpi=100)
    table = markdown_table(results, predicted, args.t_final)
    rows = io.StringIO(newline="")
    w = csv.writer(rows)
    w.writerow(("controller",) + COLUMNS + CSV_EXTRA)
    for name, res in results.items():
        m = res.metrics()
        pred = predicted.get(name)
        w.writerow([name] + [repr(float(getattr(m, c))) for c in COLUMNS]
                   + [m.state, bool(m.settled), "" if pred is None else repr(pred)])
    files = {"comparison.png": png.getvalue(), "metrics.md": table.encode("utf-8"),
             "report.md": report_markdown(truth, results, predicted, args.t_final, args.step).encode("utf-8"),
             "metrics.csv": rows.getvalue().encode("utf-8")}
    try:
        for fname, data in files.items():
            _write(out / fname, data)
    except OSError as exc:
        parser.error(str(exc))
    sys.stdout.write(table)
    sys.stdout.write("\n" + explanation(truth, results, predicted))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
