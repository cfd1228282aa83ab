"""Benchmark: the feasible ranges of the four operating-point sliders, per analysis.

What the dashboard computes after the bars (owpp_dash.controls.input_hints.feasibility:
owpp_model.feasible_box over the slider ranges, 17 grid points each, edges
bisected to 1e-3 pu), beside one analysis (pa.analyse) measured in the same
run so that the ratio holds on a loaded machine.

    python benchmarks/bench_feasibility.py
"""

from __future__ import annotations

import dataclasses
import os
import sys

sys.path.insert(0, os.path.dirname(__file__))

from timing import median_ms  # noqa: E402

import owpp_model as om  # noqa: E402
from owpp_dash.controls import input_hints as ih  # noqa: E402
from owpp_dash.pipeline import analysis as pa  # noqa: E402


def main() -> None:
    cases = {
        "light, paper options": pa.DashInputs(),
        "heavy, paper options": dataclasses.replace(
            pa.DashInputs(), **{k: getattr(om.HEAVY, k) for k in ("Pw", "Qw", "P", "Vt")}),
        "light, unity-pf inverter": pa.DashInputs(inverter_target="unity_pf"),
        "light, no HVDC": pa.DashInputs(hvdc=False),
    }
    print(f"{'case':28s} {'feasibility ms':>15s} {'one analysis ms':>16s} {'ratio':>7s}")
    for name, inputs in cases.items():
        f = median_ms(lambda inputs=inputs: ih.feasibility(inputs), runs=9)
        a = median_ms(lambda inputs=inputs: pa.analyse(inputs), runs=51)
        print(f"{name:28s} {f:15.1f} {a:16.2f} {f / a:7.0f}")


if __name__ == "__main__":
    main()
