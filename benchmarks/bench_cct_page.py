"""Benchmark: the Atlas tab's CCT map, as the page computes it (one worker thread, one core).

``owpp_dash.views.atlas_cct.compute_cct`` at the default point (light, Pw x P): a 12 x 12 grid,
four controllers (none, PSS, fixed and re-designed lead-lag), the study's default fault,
CCT (the transient one: first and back swing) to 5 ms up to 2 s; the designs of the ζ_min
map (computed once, outside the timing).
Reports the wall time of each of ``--runs`` maps (median), the simulations per map, and
how long a cancel takes to end the map: another thread sets the cancel event at
0.5, 1.0, 1.5, ... s into a map (mid-part, as a Stop press is), timed to the raise.

Run from the repo root: ``python benchmarks/bench_cct_page.py [--runs 3]``.
"""

from __future__ import annotations

import argparse
import statistics
import threading
import time

from timing import times_s

from owpp_dash.pipeline.analysis import DashInputs
from owpp_dash.views import atlas_cct as cct
from owpp_dash.views import atlas_view as av
from owpp_model.simulation.result import Cancelled


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3)
    args = ap.parse_args()
    inputs = DashInputs()
    design = av.compute_atlas(inputs, "Pw × P").design
    maps = []
    ts = times_s(lambda: maps.append(cct.compute_cct(inputs, "Pw", "P", design)), args.runs)
    print(f"CCT map {cct.CCT_GRID_N} x {cct.CCT_GRID_N} x 4 controllers: median "
          f"{statistics.median(ts):.1f} s (runs {', '.join(f'{t:.1f}' for t in ts)}), "
          f"{maps[-1].runs} simulations")
    stops = []
    for k in range(2 * args.runs):
        stop = threading.Event()
        mark: dict[str, float] = {}

        def press(stop=stop, mark=mark) -> None:
            mark["t"] = time.perf_counter()
            stop.set()

        timer = threading.Timer(0.5 * (k + 1), press)
        timer.start()
        try:
            cct.compute_cct(inputs, "Pw", "P", design, cancel=stop)
        except Cancelled:
            stops.append(time.perf_counter() - mark["t"])
        timer.cancel()
    print(f"cancel -> ended ({len(stops)} presses): median {1e3 * statistics.median(stops):.0f} ms "
          f"(max {1e3 * max(stops):.0f} ms)")


if __name__ == "__main__":
    main()
