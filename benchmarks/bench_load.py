"""Load benchmark (issue 13, Deliver 6): a probe's slider round trip while 12 sessions Compare.

One run (tests/load_harness.py, in this process: a real viser server on
127.0.0.1, websocket clients, no browser): ``--sessions`` sessions at the heavy
Table 1 point press *Compare all* (none, PSS, lead-lag, neural) at once; a
probe session moves its Pw slider again and again until all have finished,
timing each move from its ``GuiUpdateMessage`` sent to the fresh bar figure
received on its websocket. Before the load the same probe is timed idle.

    python benchmarks/bench_load.py [--sessions 12] [--idle 30] [--json out.json]

Prints the probe's median and p90 round trip under load (budget: p90 <=
150 ms), idle, the wall time of the Compare runs and the process's CPU
seconds over them. Exit code 1 if the p90 under load exceeds the budget.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
import load_harness as lh  # noqa: E402  (the tests' load driver)

BUDGET_P90_S = 0.150


def _p90(xs: list[float]) -> float:
    s = sorted(xs)
    return s[int(0.9 * (len(s) - 1))]


def _idle(n: int) -> list[float]:
    """The probe's round trips with nothing else running (its own server)."""
    h = lh.Harness()
    try:
        p = lh.connect_probe(h)
        p.settle()
        return [p.round_trip(lh.PROBE_VALUES[k % len(lh.PROBE_VALUES)]) for k in range(n)]
    finally:
        h.close()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sessions", type=int, default=12)
    ap.add_argument("--idle", type=int, default=30, help="idle probe moves measured first")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args(argv)
    idle = _idle(args.idle)
    h = lh.Harness()
    try:
        r = lh.run_load(h, args.sessions)
    finally:
        h.close()
    t = r.round_trips
    out = {"sessions": args.sessions, "probe_moves": len(t),
           "median_ms": statistics.median(t) * 1e3, "p90_ms": _p90(t) * 1e3,
           "max_ms": max(t) * 1e3, "idle_median_ms": statistics.median(idle) * 1e3,
           "idle_p90_ms": _p90(idle) * 1e3, "compare_wall_s": r.wall_s, "cpu_s": r.cpu_s}
    print(f"{args.sessions} sessions Compare all: {r.wall_s:.1f} s wall, {r.cpu_s:.1f} CPU-s; "
          f"probe {len(t)} moves: median {out['median_ms']:.0f} ms, p90 {out['p90_ms']:.0f} ms "
          f"(budget {BUDGET_P90_S * 1e3:.0f}), max {out['max_ms']:.0f} ms; idle median "
          f"{out['idle_median_ms']:.0f} ms, p90 {out['idle_p90_ms']:.0f} ms", flush=True)
    if args.json:
        args.json.write_text(json.dumps(out, indent=2))
    return 0 if _p90(t) <= BUDGET_P90_S else 1


if __name__ == "__main__":
    sys.exit(main())
