"""Benchmark: the 3D diagram's cost per animation frame during playback; budget 20 ms.

The animation runs at 30 fps on the server beside the simulation, so one frame
(node poses, labels, dials) must cost far less than its 33 ms. (Moved here from
a timed unit test; the lead-lag design's time is in ``bench_simulate.py``.)

    python benchmarks/bench_scene_frame.py
"""

from __future__ import annotations

import statistics
import time

import numpy as np
import viser

from owpp_dash.scene import SystemScene

FRAME_BUDGET_MS = 20.0
"""Budget of one diagram frame, ms."""


def frame_ms(server: viser.ViserServer, seconds: float = 3.0) -> float:
    """Mean server-side cost of one frame over ``seconds`` of playback, ms."""
    scene = SystemScene(server, fps=30.0)
    try:
        t = np.linspace(0.0, 20.0, 20001)
        scene.load_run(t, {"delta": 0.5 + 0.4 * np.sin(2 * np.pi * t)}, autoplay=True)
        time.sleep(seconds)
        return 1e3 * scene.render_seconds / max(scene.frames, 1)
    finally:
        scene.close()


if __name__ == "__main__":
    srv = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        runs = [frame_ms(srv) for _ in range(3)]
    finally:
        srv.stop()
    print(f"diagram frame: median {statistics.median(runs):.2f} ms over 3 runs of 3 s "
          f"(budget {FRAME_BUDGET_MS:.0f} ms)")
