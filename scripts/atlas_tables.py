"""Print the atlas tables of docs/reproduction.md (claim 3 over the operating range).

    PYTHONPATH=$PWD python scripts/atlas_tables.py
"""

from __future__ import annotations

import sys

from owpp_model.paper.claim3 import to_markdown
from owpp_model.paper.claim3_atlas import atlas_verdict, verdict_tables

TITLES = {"ss": "ζ_min over the 40 × 40 map around each Table 1 point",
          "gain": "Re-designing the lead-lag in every cell against the fixed design, and the PSS",
          "cct": "Transient critical clearing time over the 12 × 12 map (fault at the infinite bus), "
                 "and the post-fault equilibrium's small-signal stability",
          "window": "The CCT against the simulation window (fault at the infinite bus)"}


def main() -> int:
    v = atlas_verdict()
    for key, tab in verdict_tables(v).items():
        print(f"<!-- atlas:{key} -->\n**{TITLES[key]}**\n\n{to_markdown(tab)}\n")
    print(", ".join(f"{k}: {s:.1f} s" for k, s in v.seconds.items()), file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
