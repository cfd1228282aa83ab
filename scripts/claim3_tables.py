"""Print the claim-3 tables of docs/reproduction.md (markdown) and the study's run time.

    PYTHONPATH=$PWD python scripts/claim3_tables.py [--parts abdef]
"""

from __future__ import annotations

import argparse
import sys
import time

from owpp_model.paper.claim3 import run_study, tables, to_markdown

TITLES = {"headroom": "M2's headroom at the points of the study",
          "a": "(a) main: heavy paper scenario, real limits",
          "b": "(b) ζ-target sensitivity of the lead-lag (design_lead_lag)",
          "c": "(c) neural: learning online vs weights frozen",
          "d": "(d) off-design: ITAE of Δω (or the pole slip) at each run point",
          "e": "(e) with and without the actuator's headroom (modulation) limit",
          "f": "(f) the paper's linear test: ΔM2 = 0.01 at 0 s, ΔPw = 0.1 pu at 5 s, linear model"}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--parts", default="abdef",
                    help="tables to compute (a, b, d, e, f; c comes with a)")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    study = run_study(parts=args.parts, log=lambda m: print(m, file=sys.stderr))
    total = time.perf_counter() - t0
    for key, tab in tables(study).items():
        print(f"<!-- claim3:{key} -->\n**{TITLES[key]}**\n\n{to_markdown(tab)}\n")
    print(f"study wall time {total:.1f} s ({', '.join(f'{k}: {v:.1f} s' for k, v in study.seconds.items())})",
          file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
