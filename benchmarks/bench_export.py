"""Benchmark: "Download results (zip)" — the first download of a server process and later ones.

Each sample is a fresh Python process (the first download pays the
process-wide one-off costs: reading plotly.js, the first imports). The child
starts the dashboard in-process (``tests/harness.py``: a real viser server and
a websocket client), waits for the first analysis and sweep, runs *Compare
all* (none, PSS, lead-lag, neural on the default disturbance), then presses
**Download results (zip)** and times press -> zip received by the client
(the bundle built, sent in parts over the websocket, reassembled), first once,
then ``--later`` more times. The first download starts as soon as the page
says "Finished", while the once-per-process compression of plotly.js that a
finished simulation starts on a background thread (``owpp_dash.export.bundle.warm_up``)
may still run; the child also times that one-off cost alone (afterwards)
and ``Session.export_bytes()`` alone, and reports the zip's size and its
members' sizes.

    python benchmarks/bench_export.py [--runs 5] [--later 3] [--json out.json]

Budget: first download <= 2 s (issue 12). Exit code 1 if the median of the
first downloads exceeds it.
"""

from __future__ import annotations

import argparse
import io
import json
import os
import statistics
import subprocess
import sys
import time
import zipfile
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
BUDGET_S = 2.0


def _download(client: Any) -> tuple[float, bytes]:
    """Press the export button; seconds until the client holds the whole zip, and the zip."""
    name = "owpp-dash-results.zip"
    client.downloads.pop(name, None)
    t0 = time.perf_counter()
    client.click(client.controls.export_button)
    data = client.wait_for(lambda: client.downloads.get(name), timeout=120.0, what="the zip")
    return time.perf_counter() - t0, data


def child(later: int) -> dict[str, Any]:
    """One fresh process: set up a session with four runs, then download."""
    sys.path.insert(0, str(ROOT / "tests"))
    from harness import Harness  # noqa: PLC0415 - the tests' in-process harness

    h = Harness()
    try:
        c = h.connect()
        c.settle()
        c.click(c.controls.run_group, "Compare all")
        c.wait_sim("Finished", timeout=300.0)
        first, data = _download(c)
        again = [_download(c)[0] for _ in range(later)]
        t0 = time.perf_counter()
        c.session.export_bytes()
        build = time.perf_counter() - t0
        from plotly.offline import get_plotlyjs  # noqa: PLC0415

        from owpp_dash.export import zipwrite  # noqa: PLC0415

        t0 = time.perf_counter()
        zipwrite.deflated(get_plotlyjs().encode())     # what the warm-up does, timed alone
        one_off = time.perf_counter() - t0
        z = zipfile.ZipFile(io.BytesIO(data))
        members = {i.filename: [i.file_size, i.compress_size] for i in z.infolist()}
        runs = c.session.model.runs_copy()
        return {"first_s": first, "later_s": again, "build_s": build, "one_off_s": one_off,
                "zip_bytes": len(data),
                "members": members, "runs": {k: int(r.t.size) for k, r in runs.items()}}
    finally:
        h.close()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5, help="fresh processes (first downloads)")
    ap.add_argument("--later", type=int, default=3, help="later downloads per process")
    ap.add_argument("--json", type=Path, help="write the samples here")
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        print(json.dumps(child(args.later)))
        return 0
    env = {**os.environ, "PYTHONPATH": f"{ROOT}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"}
    samples = []
    for k in range(args.runs):
        out = subprocess.run([sys.executable, __file__, "--child", "--later", str(args.later)],
                             capture_output=True, text=True, env=env, check=True, cwd=ROOT)
        s = json.loads(out.stdout.strip().splitlines()[-1])
        samples.append(s)
        print(f"process {k + 1}: first {s['first_s']:.2f} s, later "
              + ", ".join(f"{v:.2f}" for v in s["later_s"]) + f" s, bundle alone "
              f"{s['build_s']:.2f} s, zip {s['zip_bytes'] / 1e6:.2f} MB; plotly.js read and "
              f"deflated once (warm-up) {s['one_off_s']:.2f} s", flush=True)
    first = statistics.median(s["first_s"] for s in samples)
    later = statistics.median(v for s in samples for v in s["later_s"])
    build = statistics.median(s["build_s"] for s in samples)
    once = statistics.median(s["one_off_s"] for s in samples)
    print(f"\nmedian first download {first:.2f} s (budget {BUDGET_S:g} s), later {later:.2f} s, "
          f"bundle alone {build:.2f} s, one-off plotly.js {once:.2f} s; runs "
          f"{samples[-1]['runs']} samples")
    for name, (size, comp) in samples[-1]["members"].items():
        print(f"  {name:22s} {size / 1e3:9.1f} kB -> {comp / 1e3:8.1f} kB")
    if args.json:
        args.json.write_text(json.dumps(samples, indent=2))
    return 0 if first <= BUDGET_S else 1


if __name__ == "__main__":
    sys.exit(main())
