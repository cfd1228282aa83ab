"""Live 3D single-line diagram, played back on a synthetic swinging trajectory.

Starts a viser server with :class:`owpp_dash.scene.SystemScene` and feeds it a
made-up (not simulated) run: a steady operating point, a 7-cycle three-phase
fault on the infinite bus at t = 1 s, then a decaying 1 Hz electromechanical
swing of the generator. The rotor needle swings with delta, the flows change,
the fault flashes, and the Play / Time / Speed controls drive the playback.

    python examples/scene_demo.py --port 8080

Open the printed address in a browser. Ctrl-C stops it.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import viser

from owpp_dash.scene import SceneState, SystemScene

#: Fault on the infinite bus: start (s) and duration (7 cycles at 50 Hz).
FAULT_START = 1.0
FAULT_DURATION = 7 / 50.0


def synthetic_run(t_end: float = 12.0, dt: float = 0.01) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """A made-up trajectory with the shape of a post-fault EM swing.

    Parameters
    ----------
    t_end : float, optional
        Length of the run, s.
    dt : float, optional
        Sample period, s.

    Returns
    -------
    t : numpy.ndarray, shape (n,)
        Sample times, s.
    y : dict of str to numpy.ndarray
        The :class:`~owpp_dash.scene.SceneState` fields, shape (n,) each,
        and ``"fault"`` (object array of ``None`` / ``"infinite_bus"``).
    """
    t = np.arange(0.0, t_end + 0.5 * dt, dt)
    fault_on = (t >= FAULT_START) & (t < FAULT_START + FAULT_DURATION)
    tau = np.clip(t - FAULT_START, 0.0, None)
    swing = np.where(t >= FAULT_START, np.exp(-0.22 * tau) * np.sin(2 * np.pi * 1.05 * tau), 0.0)
    delta0, P0, Pw = 0.75, 0.5, 0.9
    delta = delta0 + 0.45 * swing
    Pe = P0 + 0.9 * (delta - delta0)
    Pe = np.where(fault_on, 0.08, Pe)
    Phvdc = np.where(fault_on, 0.25, Pw - 0.04 * swing)
    Vdc = 2.0 + 0.12 * np.exp(-2.0 * tau) * (t >= FAULT_START) - 0.01 * swing
    VB = np.where(fault_on, 0.0, 1.0)
    Vm = np.where(fault_on, 0.32, 1.0 - 0.035 * swing)
    Vt = np.where(fault_on, 0.55, 1.0 - 0.02 * swing)
    Pline = np.where(fault_on, 0.0, Pe + Phvdc)
    y = {
        "delta": delta, "Pe": Pe, "Qe": 0.15 + 0.2 * swing + 0.8 * fault_on, "Vt": Vt,
        "Vm": Vm, "VB": VB, "Pw": np.full_like(t, Pw), "Qw": np.full_like(t, 0.1),
        "V1": 1.0 + 0.01 * swing, "Vdc": Vdc, "Phvdc": Phvdc,
        "Qhvdc": 0.1 - 0.1 * swing + 0.5 * fault_on, "Pline": Pline,
        "fault": np.array(["infinite_bus" if f else None for f in fault_on], dtype=object),
    }
    return t, y


def steady_state() -> SceneState:
    """The synthetic run's pre-fault operating point."""
    t, y = synthetic_run(t_end=0.0)
    return SceneState(**{k: float(v[0]) for k, v in y.items() if k != "fault"})


def build(server: viser.ViserServer, *, autoplay: bool = True, fps: float = 30.0) -> SystemScene:
    """Build the diagram, its playback GUI and load the synthetic run.

    Parameters
    ----------
    server : viser.ViserServer
        Server to draw into.
    autoplay : bool, optional
        Start the playback at once.
    fps : float, optional
        Frame rate of the scene's update loop.

    Returns
    -------
    SystemScene
        The scene (call ``close()`` when done).
    """
    server.gui.configure_theme(show_share_button=False, control_width="medium")
    scene = SystemScene(server, fps=fps)
    scene.show_state(steady_state())
    with server.gui.add_folder("Playback"):
        scene.add_playback_gui(server.gui)
    t, y = synthetic_run()
    scene.load_run(t, y, autoplay=autoplay)
    return scene


def main() -> None:
    """Start the server and keep it running (Ctrl-C to stop)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--host", default="127.0.0.1")
    ap.add_argument("--port", type=int, default=8080)
    ap.add_argument("--no-autoplay", action="store_true")
    args = ap.parse_args()
    server = viser.ViserServer(host=args.host, port=args.port)
    scene = build(server, autoplay=not args.no_autoplay)
    print(f"scene demo on http://{args.host}:{server.get_port()}", flush=True)
    try:
        while True:
            time.sleep(1.0)
    except KeyboardInterrupt:
        pass
    finally:
        scene.close()
        server.stop()


if __name__ == "__main__":
    main()
