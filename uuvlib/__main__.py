"""Headless report: ``python -m uuvlib --out DIR``.

Runs the six controllers on the default scenario -- nominal belief; a perturbed
truth (spread 0.2, seed 1) with a 0.5 m/s current; a 1 m step for 40 s -- and
writes ``comparison.png``, ``metrics.md`` and ``metrics.csv`` to DIR, printing
the Markdown table.
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

COLUMNS = ("rise_time", "settling_time", "overshoot", "steady_state_error", "peak_thrust",
           "thrust_effort", "saturated_time")
HEADER = ("controller", "rise [s]", "settling 2 % [s]", "overshoot [%]", "e_ss [m]", "peak |T| [N]",
          "∫|T|dt [N s]", "saturated [s]")


def run_scenario(t_final=40.0, step=1.0, seed=1, v_c=0.5):
    import uuvlib as uv

    belief = uv.VehicleParams()
    truth = uv.VehicleParams(v_c=v_c).perturbed(0.2, seed=seed)
    results = {C.name: uv.simulate(C(belief), truth, step, t_final=t_final) for C in uv.CONTROLLERS}
    return truth, results


def markdown_table(results) -> str:
    rows = ["| " + " | ".join(HEADER) + " |", "|" + "---|" * len(HEADER)]
    for name, res in results.items():
        m = res.metrics()
        vals = [getattr(m, c) for c in COLUMNS]
        cells = [f"{x:.4f}" if c == "steady_state_error" else f"{x:.2f}" for c, x in zip(COLUMNS, vals)]
        if not m.settled:
            cells[1] = "did not settle"
        rows.append("| " + " | ".join([name] + cells) + " |")
    return "\n".join(rows) + "\n"


def main(argv=None):
    parser = argparse.ArgumentParser(prog="python -m uuvlib", description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True, help="output directory (created if missing)")
    parser.add_argument("--t-final", type=float, default=40.0, help="simulated time, s (default 40)")
    parser.add_argument("--step", type=float, default=1.0, help="step size, m (default 1)")
    args = parser.parse_args(argv)
    if not args.t_final > 0:
        parser.error(f"--t-final must be > 0 s; got {args.t_final}")

    import matplotlib

    matplotlib.use("Agg")
    from . import plotting

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    truth, results = run_scenario(args.t_final, args.step)
    fig = plotting.compare_figure(results)
    fig.suptitle(f"six controllers, nominal belief; truth m={truth.m:.2f}, mu1={truth.mu1:.1f}, "
                 f"mu2={truth.mu2:.1f}, alpha={truth.alpha:.3f}, v_c={truth.v_c} m/s", fontsize=9)
    fig.savefig(out / "comparison.png", dpi=100)
    table = markdown_table(results)
    (out / "metrics.md").write_text(table)
    with open(out / "metrics.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(("controller",) + COLUMNS + ("settled",))
        for name, res in results.items():
            m = res.metrics()
            w.writerow([name] + [repr(float(getattr(m, c))) for c in COLUMNS] + [bool(m.settled)])
    sys.stdout.write(table)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
