"""Live 3D single-line diagram of the system in the viser viewport.

The diagram draws, left to right, the offshore wind farm (turbines whose rotors
turn at a speed proportional to the wind power ``Pw``), its collector bus
``V1``, the offshore rectifier, the DC cable, the onshore inverter, the PCC
bus, the synchronous generator (SG) with its transformer ``Xt`` and a rotor
needle at the load angle ``delta``, the line ``X3`` and the infinite bus.
Buses are coloured by their voltage deviation (blue below nominal, red above,
saturating at 0.1 pu), power flows are small spheres moving along the lines
(speed proportional to the power, direction by its sign) and a fault flashes
at the faulted bus.

The module holds no physics: the dashboard hands it :class:`SceneState`
snapshots (an operating point) or a whole run (arrays over time) and the scene
only draws them. One daemon thread renders at about ``fps`` frames a second
while something moves and sleeps on an event otherwise.

Examples
--------
>>> server = viser.ViserServer(host="127.0.0.1", port=8080)   # doctest: +SKIP
>>> scene = SystemScene(server)                                 # doctest: +SKIP
>>> scene.show_state(SceneState(delta=0.8, Pe=0.5, ...))        # doctest: +SKIP
>>> scene.load_run(res.t, {**res.y, "fault": fault_labels})     # doctest: +SKIP
>>> scene.add_playback_gui(server.gui)                          # doctest: +SKIP
>>> scene.play()                                                # doctest: +SKIP
"""

from __future__ import annotations

import dataclasses
import logging
import math
import threading
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import viser

__all__ = [
    "FAULT_LOCATIONS",
    "NUMERIC_FIELDS",
    "PlaybackControls",
    "Run",
    "SceneState",
    "SystemScene",
    "camera_pose",
    "set_initial_camera",
    "voltage_color",
]

_log = logging.getLogger(__name__)

#: Where a fault can be drawn (``SceneState.fault``), besides ``None``.
FAULT_LOCATIONS: tuple[str, ...] = ("pcc", "infinite_bus")

#: Colour of a bus at nominal voltage, and at -span / +span deviation (RGB).
COLOR_NOMINAL: tuple[int, int, int] = (96, 104, 118)
COLOR_LOW: tuple[int, int, int] = (24, 92, 230)
COLOR_HIGH: tuple[int, int, int] = (226, 36, 36)

#: Turbine rotor speed per pu of wind power, rad/s.
ROTOR_RAD_PER_S_PER_PU: float = 2.0 * math.pi * 0.5
#: Speed of the flow markers per pu of power, scene units per second.
FLOW_UNITS_PER_S_PER_PU: float = 1.2
#: Spacing of the flow markers along a path, scene units.
FLOW_SPACING: float = 0.55
#: Flow markers are hidden below this |P| (pu).
FLOW_MIN_POWER: float = 0.02
#: Fault flash frequency (Hz) and the wall-clock time (s) a flash is held
#: after a fault that playback skipped over or that ended (short faults such
#: as 7 cycles are shorter than a few frames at 1x).
FAULT_FLASH_HZ: float = 4.0
FAULT_HOLD_S: float = 0.35
#: Tilt (deg) of the generator's dial towards the camera.
SG_DIAL_TILT_DEG: float = 35.0
#: Nominal DC voltage (pu) used to colour the cable.
VDC_NOMINAL: float = 2.0


@dataclass(frozen=True)
class SceneState:
    """One instant of the system, as the diagram draws it.

    Everything is per unit, angles in rad. Powers are positive in the
    direction of the drawn arrows: from the wind farm into the rectifier
    (``Pw``), from the inverter into the PCC (``Phvdc``), from the SG into
    the PCC (``Pe``) and from the PCC into the infinite bus (``Pline``).

    Parameters
    ----------
    delta : float
        SG load angle, rad, measured from the infinite bus.
    Pe, Qe : float
        SG electrical active and reactive power, pu.
    Vt : float
        SG terminal voltage magnitude, pu.
    Vm : float
        PCC voltage magnitude, pu.
    VB : float
        Infinite-bus voltage magnitude, pu (0 during a fault there).
    Pw, Qw : float
        Wind-farm active and reactive power, pu.
    V1 : float
        Wind-farm terminal voltage magnitude, pu.
    Vdc : float
        DC-link voltage, pu (nominal 2.0).
    Phvdc, Qhvdc : float
        Active and reactive power the inverter delivers to the PCC, pu.
    Pline : float
        Active power in the line X3 from the PCC to the infinite bus, pu.
    fault : {None, "pcc", "infinite_bus"}
        Bus with a three-phase fault on it at this instant.
    hvdc : bool
        Whether the HVDC link and the wind farm exist (the SG-only system
        otherwise; the offshore part is hidden).
    """

    delta: float
    Pe: float
    Qe: float
    Vt: float
    Vm: float
    VB: float
    Pw: float
    Qw: float
    V1: float
    Vdc: float
    Phvdc: float
    Qhvdc: float
    Pline: float
    fault: str | None = None
    hvdc: bool = True

    def __post_init__(self) -> None:
        if self.fault is not None and self.fault not in FAULT_LOCATIONS:
            raise ValueError(f"fault must be None or one of {FAULT_LOCATIONS}, got {self.fault!r}")


#: The float fields of :class:`SceneState`, in order.
NUMERIC_FIELDS: tuple[str, ...] = tuple(
    f.name for f in dataclasses.fields(SceneState) if f.name not in ("fault", "hvdc")
)

#: A quiet default, used to fill fields a run does not provide.
DEFAULT_STATE = SceneState(
    delta=0.0, Pe=0.0, Qe=0.0, Vt=1.0, Vm=1.0, VB=1.0, Pw=0.0, Qw=0.0, V1=1.0,
    Vdc=VDC_NOMINAL, Phvdc=0.0, Qhvdc=0.0, Pline=0.0, fault=None, hvdc=True,
)


def voltage_color(
    v: float, nominal: float = 1.0, span: float = 0.1
) -> tuple[int, int, int]:
    """Colour for a voltage magnitude by its deviation from nominal.

    Linear from :data:`COLOR_LOW` (blue, at ``nominal - span`` and below)
    through :data:`COLOR_NOMINAL` (slate grey, at ``nominal``) to
    :data:`COLOR_HIGH` (red, at ``nominal + span`` and above).

    Parameters
    ----------
    v : float
        Voltage magnitude, pu.
    nominal : float, optional
        Nominal voltage, pu.
    span : float, optional
        Deviation (pu) at which the colour saturates; must be positive.

    Returns
    -------
    tuple of int
        RGB, each in 0..255. Red minus blue is non-decreasing in ``v``.
    """
    if span <= 0:
        raise ValueError("span must be positive")
    x = (float(v) - nominal) / span
    if not math.isfinite(x):
        x = -1.0 if x < 0 or math.isnan(x) else 1.0
    x = min(1.0, max(-1.0, x))
    end = COLOR_HIGH if x >= 0 else COLOR_LOW
    a = abs(x)
    return tuple(int(round(m + a * (e - m))) for m, e in zip(COLOR_NOMINAL, end, strict=True))


# ----------------------------------------------------------------------------
# A run to play back
# ----------------------------------------------------------------------------

_FAULT_CODES: dict[str | None, int] = {None: 0, "pcc": 1, "infinite_bus": 2}
_FAULT_NAMES: tuple[str | None, ...] = (None, "pcc", "infinite_bus")


def _fault_code(value: Any) -> int:
    if value is None:
        return 0
    if isinstance(value, (bool, np.bool_)):
        raise ValueError("a fault is named by its bus, not by a bool")
    if isinstance(value, (int, np.integer)):
        if 0 <= int(value) < len(_FAULT_NAMES):
            return int(value)
        raise ValueError(f"fault code must be 0, 1 or 2, got {value}")
    if isinstance(value, float) and math.isnan(value):
        return 0
    name = str(value).strip().lower()
    if name in ("", "none", "no", "off"):
        return 0
    if name not in _FAULT_CODES:
        raise ValueError(f"unknown fault location {value!r}; use one of {FAULT_LOCATIONS}")
    return _FAULT_CODES[name]


class Run:
    """A simulation to play back: samples of :class:`SceneState` over time.

    Parameters
    ----------
    t : array_like, shape (n,)
        Sample times, s, non-decreasing, n >= 1.
    states : list of SceneState or mapping of str to array_like
        Either one state per sample, or arrays of shape (n,) keyed by the
        field names of :class:`SceneState`. A mapping may hold other keys
        (they are ignored, so a simulator's output dict can be passed
        directly) and may lack fields, which are then taken from ``base``.
        ``"fault"`` holds per-sample bus names (``None``/``""`` for no fault,
        ``"pcc"``, ``"infinite_bus"``) or codes 0/1/2; ``"hvdc"`` may be a
        scalar or per-sample booleans.
    base : SceneState, optional
        Values for the fields a mapping does not provide.

    Notes
    -----
    :meth:`at` interpolates the numeric fields linearly between samples and
    holds ``fault`` and ``hvdc`` from the last sample at or before the time
    (zero-order hold), so a fault starts and ends exactly at its samples.
    """

    def __init__(
        self,
        t: np.ndarray | Sequence[float],
        states: Sequence[SceneState] | Mapping[str, Any],
        *,
        base: SceneState | None = None,
    ) -> None:
        tt = np.asarray(t, dtype=float).reshape(-1)
        n = tt.size
        if n == 0:
            raise ValueError("a run needs at least one sample")
        if not np.all(np.isfinite(tt)) or np.any(np.diff(tt) < 0):
            raise ValueError("t must be finite and non-decreasing")
        base = DEFAULT_STATE if base is None else base
        values = np.empty((n, len(NUMERIC_FIELDS)), dtype=float)
        if isinstance(states, Mapping):
            for j, name in enumerate(NUMERIC_FIELDS):
                if name in states:
                    col = np.asarray(states[name], dtype=float).reshape(-1)
                    if col.size != n:
                        raise ValueError(f"{name!r} has {col.size} samples, t has {n}")
                    values[:, j] = col
                else:
                    values[:, j] = getattr(base, name)
            fault_in = states.get("fault", None)
            if fault_in is None:
                faults = np.full(n, _FAULT_CODES[base.fault], dtype=np.int8)
            elif isinstance(fault_in, str):
                faults = np.full(n, _fault_code(fault_in), dtype=np.int8)
            else:
                seq = list(np.asarray(fault_in, dtype=object).reshape(-1))
                if len(seq) != n:
                    raise ValueError(f"'fault' has {len(seq)} samples, t has {n}")
                faults = np.array([_fault_code(v) for v in seq], dtype=np.int8)
            hvdc_in = states.get("hvdc", base.hvdc)
            hv = np.asarray(hvdc_in, dtype=bool).reshape(-1)
            if hv.size == 1:
                hv = np.full(n, bool(hv[0]))
            elif hv.size != n:
                raise ValueError(f"'hvdc' has {hv.size} samples, t has {n}")
        else:
            seq_states = list(states)
            if len(seq_states) != n:
                raise ValueError(f"{len(seq_states)} states for {n} times")
            for i, s in enumerate(seq_states):
                values[i] = [getattr(s, name) for name in NUMERIC_FIELDS]
            faults = np.array([_FAULT_CODES[s.fault] for s in seq_states], dtype=np.int8)
            hv = np.array([s.hvdc for s in seq_states], dtype=bool)
        self.t: np.ndarray = tt
        self.values: np.ndarray = values
        self.faults: np.ndarray = faults
        self.hvdc: np.ndarray = hv

    @property
    def t_start(self) -> float:
        """First sample time, s."""
        return float(self.t[0])

    @property
    def t_end(self) -> float:
        """Last sample time, s."""
        return float(self.t[-1])

    def __len__(self) -> int:
        return int(self.t.size)

    def _index(self, tq: float) -> int:
        """Index of the last sample at or before ``tq`` (clipped to the run)."""
        i = int(np.searchsorted(self.t, tq, side="right")) - 1
        return min(max(i, 0), self.t.size - 1)

    def at(self, tq: float) -> SceneState:
        """The state at time ``tq`` (clipped to the run's span).

        Parameters
        ----------
        tq : float
            Time, s.

        Returns
        -------
        SceneState
            Numeric fields linearly interpolated, ``fault``/``hvdc`` held.
        """
        tq = min(max(float(tq), self.t_start), self.t_end)
        i = self._index(tq)
        if i + 1 < self.t.size and self.t[i + 1] > self.t[i]:
            w = (tq - self.t[i]) / (self.t[i + 1] - self.t[i])
            row = self.values[i] + w * (self.values[i + 1] - self.values[i])
        else:
            row = self.values[i]
        kw = {name: float(v) for name, v in zip(NUMERIC_FIELDS, row, strict=True)}
        return SceneState(**kw, fault=_FAULT_NAMES[self.faults[i]], hvdc=bool(self.hvdc[i]))

    def fault_between(self, t0: float, t1: float) -> str | None:
        """The first fault held at any time in ``[t0, t1]``, or ``None``.

        Used by playback so that a fault shorter than one frame is still
        drawn.
        """
        lo, hi = (t0, t1) if t0 <= t1 else (t1, t0)
        i0 = self._index(lo)
        i1 = self._index(hi)
        seg = self.faults[i0 : i1 + 1]
        nz = np.flatnonzero(seg)
        return None if nz.size == 0 else _FAULT_NAMES[int(seg[nz[0]])]


# ----------------------------------------------------------------------------
# Geometry helpers
# ----------------------------------------------------------------------------


def _quat_axis_angle(axis: Sequence[float], angle: float) -> np.ndarray:
    """Unit quaternion (w, x, y, z) for a rotation of ``angle`` rad about ``axis``."""
    a = np.asarray(axis, dtype=float)
    a = a / np.linalg.norm(a)
    h = 0.5 * angle
    return np.concatenate(([math.cos(h)], math.sin(h) * a))


def _quat_z_to(direction: np.ndarray) -> np.ndarray:
    """Quaternion rotating +z onto ``direction``."""
    d = np.asarray(direction, dtype=float)
    d = d / np.linalg.norm(d)
    z = np.array([0.0, 0.0, 1.0])
    c = float(np.dot(z, d))
    if c > 1.0 - 1e-9:
        return np.array([1.0, 0.0, 0.0, 0.0])
    if c < -1.0 + 1e-9:
        return np.array([0.0, 1.0, 0.0, 0.0])
    return _quat_axis_angle(np.cross(z, d), math.acos(c))


def _torus_mesh(
    major: float, minor: float, n_major: int = 40, n_minor: int = 12
) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (V, 3) and faces (F, 3) of a torus around the y axis."""
    u = np.linspace(0.0, 2.0 * np.pi, n_major, endpoint=False)
    v = np.linspace(0.0, 2.0 * np.pi, n_minor, endpoint=False)
    uu, vv = np.meshgrid(u, v, indexing="ij")
    rr = major + minor * np.cos(vv)
    verts = np.stack([rr * np.cos(uu), minor * np.sin(vv), rr * np.sin(uu)], axis=-1)
    verts = verts.reshape(-1, 3).astype(np.float32)
    i = np.arange(n_major)[:, None]
    j = np.arange(n_minor)[None, :]
    a = i * n_minor + j
    b = ((i + 1) % n_major) * n_minor + j
    c = ((i + 1) % n_major) * n_minor + (j + 1) % n_minor
    d = i * n_minor + (j + 1) % n_minor
    faces = np.concatenate(
        [np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)]
    )
    # Both windings so that the ring is lit from either side.
    faces = np.concatenate([faces, faces[:, ::-1]]).astype(np.uint32)
    return verts, faces


def _icosphere_mesh() -> tuple[np.ndarray, np.ndarray]:
    """A unit icosahedron subdivided once: (V, 3) vertices, (F, 3) faces."""
    p = (1.0 + math.sqrt(5.0)) / 2.0
    verts = [
        (-1, p, 0), (1, p, 0), (-1, -p, 0), (1, -p, 0),
        (0, -1, p), (0, 1, p), (0, -1, -p), (0, 1, -p),
        (p, 0, -1), (p, 0, 1), (-p, 0, -1), (-p, 0, 1),
    ]
    faces = [
        (0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11),
        (1, 5, 9), (5, 11, 4), (11, 10, 2), (10, 7, 6), (7, 1, 8),
        (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8), (3, 8, 9),
        (4, 9, 5), (2, 4, 11), (6, 2, 10), (8, 6, 7), (9, 8, 1),
    ]
    vl = [np.array(v, dtype=float) / np.linalg.norm(v) for v in verts]
    cache: dict[tuple[int, int], int] = {}

    def mid(a: int, b: int) -> int:
        key = (min(a, b), max(a, b))
        if key not in cache:
            m = vl[a] + vl[b]
            vl.append(m / np.linalg.norm(m))
            cache[key] = len(vl) - 1
        return cache[key]

    out = []
    for a, b, c in faces:
        ab, bc, ca = mid(a, b), mid(b, c), mid(c, a)
        out += [(a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca)]
    return np.array(vl, dtype=np.float32), np.array(out, dtype=np.uint32)


class _Path:
    """A polyline along which flow markers travel."""

    def __init__(self, points: Sequence[Sequence[float]], spacing: float) -> None:
        pts = np.asarray(points, dtype=float)
        seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        self.points = pts
        self.s = np.concatenate(([0.0], np.cumsum(seg)))
        self.length = float(self.s[-1])
        self.n = max(2, int(round(self.length / spacing)))
        self.spacing = self.length / self.n
        self.offsets = np.arange(self.n) * self.spacing

    def positions(self, phase: float) -> np.ndarray:
        """Positions (n, 3) of the markers when the first is at arc length ``phase``."""
        s = np.mod(phase + self.offsets, self.length)
        return np.stack([np.interp(s, self.s, self.points[:, k]) for k in range(3)], axis=-1)


# ----------------------------------------------------------------------------
# Layout (z up; the diagram lies on the x-y plane, the camera looks from -y)
# ----------------------------------------------------------------------------

_Z = 0.12  # height of lines and buses above the ground
_TURBINES = ((-9.7, 1.3), (-8.2, 1.3), (-9.7, -0.9), (-8.2, -0.9))
_TOWER_H = 1.7
_BLADE_L = 0.68
_X_V1 = -6.8
_RECT = (-5.4, 0.2)
_INV = (-0.7, 0.2)
_X_PCC = 1.2
_Y_HVDC = 0.2
_Y_SG = 1.6
_Y_LINE = -1.2
_XT = (2.7, _Y_SG)
_X_SGBUS = 4.0
_SG = (5.4, _Y_SG)
_X_INF = 6.3
_COAST_X = -3.0
_X_MIN, _X_MAX = -10.9, 7.7  # ground extent
_Y_MIN, _Y_MAX = -2.5, 2.8


#: Camera that shows the whole diagram in a 16:9 viewport: position, look_at
#: and vertical field of view (deg).
CAMERA_POSITION: tuple[float, float, float] = (0.5 * (_X_MIN + _X_MAX), -11.8, 12.0)
CAMERA_LOOK_AT: tuple[float, float, float] = (0.5 * (_X_MIN + _X_MAX), -0.1, 0.8)
CAMERA_FOV_DEG: float = 45.0
CAMERA_REF_ASPECT: float = 16.0 / 9.0


def camera_pose(aspect: float = CAMERA_REF_ASPECT) -> tuple[np.ndarray, np.ndarray]:
    """Camera position and look-at point that fit the diagram in a viewport.

    The view direction is fixed; the camera backs away along it when the
    viewport is narrower than 16:9, so that the diagram's full width stays in
    view (the horizontal field of view shrinks in proportion to the aspect).

    Parameters
    ----------
    aspect : float, optional
        Viewport width / height.

    Returns
    -------
    position, look_at : numpy.ndarray, shape (3,)
    """
    look = np.asarray(CAMERA_LOOK_AT, dtype=float)
    base = np.asarray(CAMERA_POSITION, dtype=float)
    a = float(aspect) if aspect and math.isfinite(aspect) and aspect > 0 else CAMERA_REF_ASPECT
    scale = max(1.0, CAMERA_REF_ASPECT / a)
    return look + scale * (base - look), look


def set_initial_camera(target: viser.ViserServer | viser.ClientHandle) -> None:
    """Point a camera at the whole diagram.

    Parameters
    ----------
    target : viser.ViserServer or viser.ClientHandle
        A server: sets its initial camera (new connections and "Reset view"),
        framed for a 16:9 viewport. A client: moves that client's camera,
        framed for its own viewport's aspect (once the browser has reported
        its camera; until then the aiming waits for the first report).
    """
    cam = getattr(target, "initial_camera", None)
    aspect = CAMERA_REF_ASPECT
    if cam is None:
        cam = target.camera  # a ClientHandle
        if not cam.update_timestamp:
            # The client has not reported its camera yet (e.g. inside
            # on_client_connect) and viser cannot aim it before that: aim it
            # on the first report instead.
            done = threading.Event()

            @cam.on_update
            def _(_: Any) -> None:
                if not done.is_set():
                    done.set()
                    set_initial_camera(target)

            return
        if cam.image_width > 0 and cam.image_height > 0:
            aspect = cam.image_width / cam.image_height
    position, look_at = camera_pose(aspect)
    # Position first: a client camera keeps its orientation when moved, and
    # look_at then turns it towards the diagram.
    cam.fov = math.radians(CAMERA_FOV_DEG)
    cam.position = position
    cam.look_at = look_at


@dataclass
class PlaybackControls:
    """GUI handles made by :meth:`SystemScene.add_playback_gui`."""

    play_button: Any
    time_slider: Any
    speed_dropdown: Any


class SystemScene:
    """The system drawn under ``/diagram`` in a viser scene, live.

    Parameters
    ----------
    server : viser.ViserServer or viser.ClientHandle
        Where to draw: a server's scene (shared by all its clients) or one
        client's own scene (``client.scene``; a per-browser diagram).
    fps : float, optional
        Frame rate of the update loop while something moves.
    idle_motion : bool, optional
        If True (default), turbine rotors and flow markers keep moving at the
        displayed state's powers when no run is playing (until :meth:`pause`).
        If False, the scene only moves during playback and otherwise sends an
        update only when :meth:`show_state` or :meth:`seek` changes it.
    set_camera : bool, optional
        Point the camera at the whole diagram (:func:`set_initial_camera`:
        the server's initial camera, or the client's camera).
    root : str, optional
        Scene-tree name of the diagram's root frame.

    Notes
    -----
    All handle updates are made by one daemon thread inside
    ``server.atomic()``; :meth:`show_state`, :meth:`seek` and the playback
    methods only store the request and wake the thread, so they return at
    once and coalesce (latest wins) when called faster than ``fps``. While
    paused, or with nothing moving, the thread blocks on an event and sends
    nothing.
    """

    SPEEDS: tuple[float, ...] = (0.25, 0.5, 1.0, 2.0, 4.0)

    def __init__(
        self,
        server: viser.ViserServer | viser.ClientHandle,
        *,
        fps: float = 30.0,
        idle_motion: bool = True,
        set_camera: bool = True,
        root: str = "/diagram",
    ) -> None:
        if not fps > 0:
            raise ValueError("fps must be positive")
        self.server = server
        self.fps = float(fps)
        self.idle_motion = bool(idle_motion)
        self.root = root.rstrip("/") or "/diagram"
        self._lock = threading.RLock()
        self._wake = threading.Event()
        self._stop = threading.Event()
        # Displayed state and animation.
        self._state: SceneState = DEFAULT_STATE
        self._dirty = True
        self._paused = False
        self._playing = False
        self._speed = 1.0
        self._run: Run | None = None
        self._playhead = 0.0
        self._rotor_angle = 0.0
        self._flash_t = 0.0
        self._fault_hold_until = 0.0
        self._held_fault: str | None = None
        self._controls: list[PlaybackControls] = []
        self._last_gui_sync = 0.0
        self._slider_pending = False
        #: Counters for tests and benchmarks.
        self.frames = 0
        self.render_seconds = 0.0
        self._build()
        if set_camera:
            self.set_initial_camera()
        self._thread = threading.Thread(target=self._loop, name="owpp-scene", daemon=True)
        self._thread.start()

    # ------------------------------------------------------------------ build
    def _build(self) -> None:
        sc = self.server.scene
        r = self.root
        self.nodes: dict[str, Any] = {}

        def keep(name: str, handle: Any) -> Any:
            self.nodes[name] = handle
            return handle

        keep("root", sc.add_frame(r, show_axes=False))
        keep("hvdc", sc.add_frame(f"{r}/hvdc", show_axes=False))
        ac = f"{r}/ac"
        hv = f"{r}/hvdc"
        line_color = (70, 74, 84)

        def cyl(name: str, p0: Sequence[float], p1: Sequence[float], radius: float,
                color: tuple[int, int, int]) -> Any:
            a = np.asarray(p0, dtype=float)
            b = np.asarray(p1, dtype=float)
            return sc.add_cylinder(
                name, radius=radius, height=float(np.linalg.norm(b - a)), color=color,
                radial_segments=12, wxyz=_quat_z_to(b - a), position=0.5 * (a + b),
                cast_shadow=False, receive_shadow=False,
            )

        def bus(name: str, x: float, y0: float, y1: float, w: float = 0.16) -> Any:
            return sc.add_box(
                name, color=COLOR_NOMINAL, dimensions=(w, y1 - y0, 0.16),
                position=(x, 0.5 * (y0 + y1), _Z), cast_shadow=False, receive_shadow=False,
            )

        def label(name: str, text: str, pos: Sequence[float], scale: float = 1.1,
                  anchor: str = "bottom-center") -> Any:
            return sc.add_label(name, text, position=tuple(pos), font_screen_scale=scale,
                                anchor=anchor)  # type: ignore[arg-type]

        # Ground: sea under the offshore part, land under the onshore part.
        depth, yc = _Y_MAX - _Y_MIN, 0.5 * (_Y_MAX + _Y_MIN)
        sc.add_box(f"{hv}/sea", color=(110, 160, 215), dimensions=(_COAST_X - _X_MIN, depth, 0.02),
                   position=(0.5 * (_COAST_X + _X_MIN), yc, -0.02), cast_shadow=False,
                   receive_shadow=False)
        sc.add_box(f"{r}/land", color=(196, 208, 182), dimensions=(_X_MAX - _COAST_X, depth, 0.02),
                   position=(0.5 * (_X_MAX + _COAST_X), yc, -0.02), cast_shadow=False,
                   receive_shadow=False)

        # Wind turbines.
        self._rotors = []
        for k, (x, y) in enumerate(_TURBINES):
            base = f"{hv}/wind/t{k}"
            sc.add_cylinder(f"{base}/tower", radius=0.05, height=_TOWER_H, color=(235, 235, 235),
                            position=(x, y, 0.5 * _TOWER_H), radial_segments=10)
            sc.add_box(f"{base}/nacelle", color=(225, 225, 225), dimensions=(0.14, 0.3, 0.14),
                       position=(x, y, _TOWER_H + 0.05))
            rotor = sc.add_frame(f"{base}/rotor", show_axes=False,
                                 position=(x, y - 0.2, _TOWER_H + 0.05))
            sc.add_icosphere(f"{base}/rotor/hub", radius=0.07, color=(200, 200, 205))
            for b in range(3):
                ang = 2.0 * math.pi * b / 3.0
                sc.add_box(
                    f"{base}/rotor/blade{b}", color=(250, 250, 250),
                    dimensions=(0.08, 0.025, _BLADE_L),
                    wxyz=_quat_axis_angle((0, -1, 0), ang),
                    position=(0.5 * _BLADE_L * math.cos(ang + math.pi / 2) * 1.0,
                              0.0, 0.5 * _BLADE_L * math.sin(ang + math.pi / 2)),
                )
            self._rotors.append(rotor)
            # Collector cable from the tower foot to the V1 bus.
            cyl(f"{hv}/wind/collector{k}", (x, y, _Z), (_X_V1, y, _Z), 0.03, line_color)
        keep("bus_v1", bus(f"{hv}/bus_v1", _X_V1, -1.3, 1.7))
        cyl(f"{hv}/x1", (_X_V1, _Y_HVDC, _Z), (_RECT[0] - 0.45, _Y_HVDC, _Z), 0.04, line_color)

        # Converter stations: a box with the VSC diagonal.
        for name, (x, y), text in (("rectifier", _RECT, "Rectifier"),
                                   ("inverter", _INV, "Inverter")):
            sc.add_box(f"{hv}/{name}", color=(52, 62, 80), dimensions=(0.9, 0.9, 0.9),
                       position=(x, y, 0.45))
            sc.add_line_segments(
                f"{hv}/{name}_diag",
                points=np.array([[[x - 0.42, y - 0.46, 0.03], [x + 0.42, y - 0.46, 0.87]]]),
                colors=(240, 240, 240), thickness=0.035,
            )
            if name == "rectifier":
                keep("label_rectifier", label(f"{hv}/label_{name}", text, (x, y, 1.0)))
        keep("dc_cable", cyl(f"{hv}/dc_cable", (_RECT[0] + 0.45, _Y_HVDC, 0.3),
                             (_INV[0] - 0.45, _Y_HVDC, 0.3), 0.075, COLOR_NOMINAL))
        cyl(f"{hv}/x2", (_INV[0] + 0.45, _Y_HVDC, _Z), (_X_PCC, _Y_HVDC, _Z), 0.04, line_color)

        # Onshore AC side.
        keep("bus_pcc", bus(f"{ac}/bus_pcc", _X_PCC, -1.8, 2.2, w=0.2))
        cyl(f"{ac}/xt_in", (_X_PCC, _Y_SG, _Z), (_XT[0] - 0.5, _Y_SG, _Z), 0.04, line_color)
        cyl(f"{ac}/xt_out", (_XT[0] + 0.5, _Y_SG, _Z), (_X_SGBUS, _Y_SG, _Z), 0.04, line_color)
        ring_v, ring_f = _torus_mesh(0.32, 0.045)
        for k, dx in enumerate((-0.2, 0.2)):
            sc.add_mesh_simple(f"{ac}/xt_coil{k}", ring_v, ring_f, color=(160, 110, 40),
                               position=(_XT[0] + dx, _XT[1], 0.45), cast_shadow=False)
        cyl(f"{ac}/xt_stem", (_XT[0] - 0.5, _Y_SG, _Z), (_XT[0] - 0.5, _Y_SG, 0.45), 0.03,
            line_color)
        cyl(f"{ac}/xt_stem2", (_XT[0] + 0.5, _Y_SG, _Z), (_XT[0] + 0.5, _Y_SG, 0.45), 0.03,
            line_color)
        keep("bus_sg", bus(f"{ac}/bus_sg", _X_SGBUS, _Y_SG - 0.7, _Y_SG + 0.7))
        cyl(f"{ac}/sg_lead", (_X_SGBUS, _Y_SG, _Z), (_SG[0] - 0.75, _Y_SG, _Z), 0.04, line_color)

        # Synchronous generator: a dial tilted towards the camera, its stator
        # ring coloured by Vt, a rotor needle at delta (0 = the infinite bus).
        sc.add_box(f"{ac}/sg_pedestal", color=(120, 124, 132), dimensions=(0.9, 0.5, 0.1),
                   position=(_SG[0], _SG[1], 0.05))
        cyl(f"{ac}/sg_post", (_SG[0], _SG[1], 0.05), (_SG[0], _SG[1], 0.5), 0.06, (120, 124, 132))
        sg = f"{ac}/sg"
        sc.add_frame(sg, show_axes=False, position=(_SG[0], _SG[1], 0.95),
                     wxyz=_quat_axis_angle((1, 0, 0), -math.radians(SG_DIAL_TILT_DEG)))
        sg_v, sg_f = _torus_mesh(0.7, 0.08, 48, 12)
        keep("sg_stator", sc.add_mesh_simple(f"{sg}/stator", sg_v, sg_f, color=COLOR_NOMINAL))
        sc.add_cylinder(f"{sg}/disc", radius=0.62, height=0.1, color=(232, 234, 238),
                        wxyz=_quat_axis_angle((1, 0, 0), math.pi / 2), radial_segments=40)
        for k in range(12):
            ang = math.radians(30.0 * k)
            long = k % 3 == 0
            rr = 0.55 if long else 0.57
            sc.add_box(f"{sg}/tick{k}", color=(90, 90, 100) if k else (20, 20, 20),
                       dimensions=(0.12 if long else 0.07, 0.02, 0.025),
                       wxyz=_quat_axis_angle((0, -1, 0), ang),
                       position=(rr * math.cos(ang), -0.06, rr * math.sin(ang)))
        rotor = sc.add_frame(f"{sg}/rotor", show_axes=False, position=(0.0, -0.08, 0.0))
        sc.add_box(f"{sg}/rotor/needle", color=(210, 30, 30), dimensions=(0.5, 0.03, 0.07),
                   position=(0.25, 0.0, 0.0))
        sc.add_box(f"{sg}/rotor/pole", color=(60, 60, 70), dimensions=(0.16, 0.03, 0.16),
                   position=(-0.06, 0.0, 0.0))
        self._sg_rotor = keep("sg_rotor", rotor)

        # Line X3 and the infinite bus (a grid symbol: hatched pylon).
        cyl(f"{ac}/x3", (_X_PCC, _Y_LINE, _Z), (_X_INF, _Y_LINE, _Z), 0.04, line_color)
        keep("bus_inf", bus(f"{ac}/bus_inf", _X_INF, _Y_LINE - 0.8, _Y_LINE + 0.8, w=0.3))
        gx, gy = _X_INF + 0.7, _Y_LINE
        hatch = []
        for k in range(6):
            z0 = 0.1 + 0.2 * k
            hatch.append([[gx - 0.35, gy, z0], [gx + 0.35, gy, z0 + 0.2]])
            hatch.append([[gx + 0.35, gy, z0], [gx - 0.35, gy, z0 + 0.2]])
        hatch += [[[gx - 0.35, gy, 0.1], [gx - 0.35, gy, 1.3]],
                  [[gx + 0.35, gy, 0.1], [gx + 0.35, gy, 1.3]],
                  [[_X_INF, gy, _Z], [gx - 0.35, gy, _Z]]]
        sc.add_line_segments(f"{ac}/grid_symbol", points=np.array(hatch),
                             colors=(90, 90, 100), thickness=0.03)

        # Flow markers: one batched mesh for all paths (one update per frame).
        paths: list[tuple[str, list[tuple[float, float, float]]]] = []
        for k, (x, y) in enumerate(_TURBINES):
            paths.append((f"collector{k}", [(x, y, _Z), (_X_V1, y, _Z)]))
        paths += [
            ("x1", [(_X_V1, _Y_HVDC, _Z), (_RECT[0] - 0.45, _Y_HVDC, _Z)]),
            ("dc", [(_RECT[0] + 0.45, _Y_HVDC, 0.3), (_INV[0] - 0.45, _Y_HVDC, 0.3)]),
            ("x2", [(_INV[0] + 0.45, _Y_HVDC, _Z), (_X_PCC, _Y_HVDC, _Z)]),
            ("xt", [(_SG[0] - 0.75, _Y_SG, _Z), (_X_SGBUS, _Y_SG, _Z),
                    (_XT[0] + 0.5, _Y_SG, _Z), (_XT[0] + 0.5, _Y_SG, 0.45),
                    (_XT[0] - 0.5, _Y_SG, 0.45), (_XT[0] - 0.5, _Y_SG, _Z),
                    (_X_PCC, _Y_SG, _Z)]),
            ("x3", [(_X_PCC, _Y_LINE, _Z), (_X_INF, _Y_LINE, _Z)]),
        ]
        self._path_names = [p[0] for p in paths]
        self._paths = [_Path(p[1], FLOW_SPACING) for p in paths]
        self._path_slices = []
        start = 0
        for p in self._paths:
            self._path_slices.append(slice(start, start + p.n))
            start += p.n
        self._n_markers = start
        self._phases = np.zeros(len(self._paths))
        dot_v, dot_f = _icosphere_mesh()
        self._marker_pos = np.concatenate([p.positions(0.0) for p in self._paths])
        self._marker_scale = np.full(self._n_markers, 0.0)
        self.nodes["flow"] = sc.add_batched_meshes_simple(
            f"{r}/flow", dot_v, dot_f,
            batched_wxyzs=np.tile([1.0, 0.0, 0.0, 0.0], (self._n_markers, 1)),
            batched_positions=self._marker_pos, batched_scales=self._marker_scale,
            batched_colors=(255, 176, 0), lod="off", cast_shadow=False, receive_shadow=False,
        )

        # Fault flash: a burst sphere and a label at each possible location.
        self._fault_nodes: dict[str, tuple[Any, Any]] = {}
        for loc, pos in (("pcc", (_X_PCC, -2.2, 0.3)),
                         ("infinite_bus", (_X_INF, _Y_LINE - 1.15, 0.3))):
            sph = sc.add_icosphere(f"{r}/fault_{loc}", radius=0.4, color=(255, 150, 0),
                                   opacity=0.75, position=pos, visible=False, cast_shadow=False,
                                   receive_shadow=False)
            lab = sc.add_label(f"{r}/fault_{loc}_label", "FAULT", position=(pos[0], pos[1],
                               pos[2] + 0.5), font_screen_scale=1.2, anchor="bottom-center",
                               visible=False)
            self._fault_nodes[loc] = (sph, lab)
            self.nodes[f"fault_{loc}"] = sph

        # Live labels.
        x_wind = 0.5 * (_TURBINES[0][0] + _TURBINES[1][0])
        self.nodes["label_wind"] = label(f"{hv}/label_wind", "", (x_wind, 1.6, _TOWER_H + 0.75))
        self.nodes["label_dc"] = label(f"{hv}/label_dc", "", (0.5 * (_RECT[0] + _INV[0]),
                                                             _Y_HVDC, 0.45))
        self.nodes["label_inverter"] = label(f"{hv}/label_inverter", "", (_INV[0], _INV[1], 1.0))
        self.nodes["label_pcc"] = label(f"{ac}/label_pcc", "", (_X_PCC, 2.2, 0.3))
        self.nodes["label_sg"] = label(f"{ac}/label_sg", "", (_SG[0], _SG[1], 1.65))
        # Legend on the front edge of the land: bus colours and flow markers.
        lx, ly = _X_MIN + 1.6, _Y_MIN + 0.5
        sc.add_label(f"{r}/legend/title", "bus |V|", position=(lx, ly, 0.05),
                     font_screen_scale=0.8, anchor="center-right")
        for k, (v, text) in enumerate(((0.9, "0.9"), (1.0, "1.0"), (1.1, "1.1 pu"))):
            x = lx + 0.35 + 0.9 * k
            sc.add_box(f"{r}/legend/v{k}", color=voltage_color(v), dimensions=(0.3, 0.3, 0.06),
                       position=(x, ly, 0.03), cast_shadow=False, receive_shadow=False)
            sc.add_label(f"{r}/legend/v{k}_text", text, position=(x + 0.2, ly, 0.05),
                         font_screen_scale=0.8, anchor="center-left")
        sc.add_icosphere(f"{r}/legend/flow", radius=0.11, color=(255, 176, 0),
                         position=(lx + 3.4, ly, 0.1), cast_shadow=False, receive_shadow=False)
        sc.add_label(f"{r}/legend/flow_text", "power flow (speed \u221d P)",
                     position=(lx + 3.6, ly, 0.05), font_screen_scale=0.8, anchor="center-left")

        # Static names of the reactances.
        for name, pos in (("X1", (0.5 * (_X_V1 + _RECT[0] - 0.45), _Y_HVDC - 0.15, _Z)),
                          ("X2", (0.5 * (_INV[0] + 0.45 + _X_PCC), _Y_HVDC - 0.15, _Z)),
                          ("Xt", (_XT[0], _Y_SG - 0.2, 0.0)),
                          ("X3", (0.5 * (_X_PCC + _X_INF), _Y_LINE - 0.15, _Z))):
            sc.add_label(f"{r}/name_{name}", name, position=pos, font_screen_scale=0.8,
                         anchor="top-center")
        self.nodes["label_inf"] = label(f"{ac}/label_inf", "", (_X_INF + 0.7, _Y_LINE, 1.45))

    def set_initial_camera(self) -> None:
        """Point the camera at the whole diagram (see :func:`set_initial_camera`).

        On a per-client scene this re-frames that browser's view for its
        current viewport (e.g. behind a "reset diagram view" button).
        """
        set_initial_camera(self.server)

    # -------------------------------------------------------------- public API
    @property
    def state(self) -> SceneState:
        """The state currently displayed (set by :meth:`show_state` or playback)."""
        with self._lock:
            return self._state

    @property
    def run(self) -> Run | None:
        """The loaded run, if any."""
        return self._run

    @property
    def time(self) -> float:
        """Playhead time, s (0 without a run)."""
        with self._lock:
            return self._playhead

    @property
    def playing(self) -> bool:
        """Whether the playhead is advancing."""
        with self._lock:
            return self._playing

    @property
    def paused(self) -> bool:
        """Whether all motion is frozen (after :meth:`pause`, until :meth:`play`)."""
        with self._lock:
            return self._paused

    @property
    def speed(self) -> float:
        """Playback speed factor."""
        with self._lock:
            return self._speed

    @property
    def rotor_angle(self) -> float:
        """Turbine rotor angle, rad (advances with Pw while moving)."""
        with self._lock:
            return self._rotor_angle

    @property
    def flow_phases(self) -> np.ndarray:
        """Arc-length phase (scene units) of the flow markers on each path."""
        with self._lock:
            return self._phases.copy()

    @property
    def path_names(self) -> tuple[str, ...]:
        """Names of the flow paths, in the order of :attr:`flow_phases`."""
        return tuple(self._path_names)

    @property
    def alive(self) -> bool:
        """Whether the update thread is running."""
        return self._thread.is_alive()

    def show_state(self, s: SceneState) -> None:
        """Display a static operating point (e.g. after a slider moves).

        Stops the playhead (the loaded run stays, so :meth:`seek` and
        :meth:`play` return to it) and returns at once; the update thread
        draws the state on its next frame.

        Parameters
        ----------
        s : SceneState
            The state to draw.
        """
        if not isinstance(s, SceneState):
            raise TypeError("show_state expects a SceneState")
        with self._lock:
            self._playing = False
            self._state = s
            self._dirty = True
        self._wake.set()

    def load_run(
        self,
        t: np.ndarray | Sequence[float],
        states: Sequence[SceneState] | Mapping[str, Any],
        *,
        base: SceneState | None = None,
        autoplay: bool = False,
    ) -> Run:
        """Load a simulation for playback and show its first sample.

        Parameters
        ----------
        t : array_like, shape (n,)
            Sample times, s.
        states : list of SceneState or mapping of str to array_like
            See :class:`Run`; a simulator's output dict with a ``"fault"``
            entry can be passed directly.
        base : SceneState, optional
            Values for fields a mapping lacks; defaults to the state shown now.
        autoplay : bool, optional
            Start playing at once.

        Returns
        -------
        Run
            The loaded run.
        """
        with self._lock:
            run = Run(t, states, base=self._state if base is None else base)
            self._run = run
            self._playhead = run.t_start
            self._playing = False
            self._state = run.at(run.t_start)
            self._held_fault = None
            self._fault_hold_until = 0.0
            self._dirty = True
            controls = list(self._controls)
        for c in controls:
            self._configure_slider(c, run)
        if autoplay:
            self.play()
        else:
            self._wake.set()
        return run

    def play(self) -> None:
        """Start (or resume) motion and, if a run is loaded, playback.

        At the end of a run, playback restarts from its beginning.
        """
        with self._lock:
            self._paused = False
            if self._run is not None:
                if self._playhead >= self._run.t_end:
                    self._playhead = self._run.t_start
                self._playing = True
            self._dirty = True
        self._wake.set()

    def pause(self) -> None:
        """Freeze everything: playback, rotors, flows, fault flashing.

        No updates are sent while paused, except for :meth:`show_state` and
        :meth:`seek`, which still redraw once.
        """
        with self._lock:
            self._paused = True
            self._playing = False
            self._dirty = True
        self._wake.set()

    def seek(self, t: float) -> None:
        """Move the playhead to time ``t`` (clipped to the run) and show that instant.

        Parameters
        ----------
        t : float
            Time, s. Numeric fields are interpolated between samples.
        """
        self._seek(t, from_gui=False)

    def _seek(self, t: float, *, from_gui: bool) -> None:
        with self._lock:
            if self._run is None:
                raise RuntimeError("no run loaded; call load_run first")
            tq = min(max(float(t), self._run.t_start), self._run.t_end)
            self._playhead = tq
            self._state = self._run.at(tq)
            self._dirty = True
            # A scrubber drag must not be written back to the slider it came from.
            self._slider_pending = self._slider_pending or not from_gui
        self._wake.set()

    def set_speed(self, x: float) -> None:
        """Set the playback speed factor (0.25 to 4).

        Parameters
        ----------
        x : float
            Simulated seconds per wall-clock second.
        """
        x = float(x)
        if not (self.SPEEDS[0] <= x <= self.SPEEDS[-1]):
            raise ValueError(f"speed must be within {self.SPEEDS[0]}..{self.SPEEDS[-1]}")
        with self._lock:
            self._speed = x
        self._wake.set()

    def add_playback_gui(self, gui: Any, *, container: Any = None) -> PlaybackControls:
        """Add Play/Pause, a time scrubber and a speed dropdown to a GUI.

        Parameters
        ----------
        gui : viser.GuiApi or container handle
            ``server.gui`` or ``client.gui``; or a folder/tab handle, in which
            case the controls go into it on ``server.gui``.
        container : folder or tab handle, optional
            A container of ``gui`` to place the controls in.

        Returns
        -------
        PlaybackControls
            The handles. Several GUIs (e.g. one per client) stay in sync.
        """
        if not hasattr(gui, "add_button"):
            container, gui = gui, self.server.gui
        if container is not None:
            with container:
                return self._make_controls(gui)
        return self._make_controls(gui)

    def close(self) -> None:
        """Stop the update thread (idempotent). The nodes stay in the scene."""
        self._stop.set()
        self._wake.set()
        if self._thread.is_alive() and threading.current_thread() is not self._thread:
            self._thread.join(timeout=5.0)

    def remove(self) -> None:
        """Stop the thread and remove the diagram from the scene."""
        self.close()
        self.nodes["root"].remove()

    def __enter__(self) -> SystemScene:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------- GUI
    def _make_controls(self, gui: Any) -> PlaybackControls:
        run = self._run
        t_end = run.t_end if run is not None else 1.0
        t_start = run.t_start if run is not None else 0.0
        button = gui.add_button("Play", icon=viser.Icon.PLAYER_PLAY,
                                hint="Play / pause the simulation in the diagram")
        slider = gui.add_slider("Time (s)", min=t_start, max=max(t_end, t_start + 1e-3),
                                step=0.01, initial_value=t_start, disabled=run is None)
        dropdown = gui.add_dropdown("Speed", options=tuple(f"{s:g}x" for s in self.SPEEDS),
                                    initial_value=f"{self._speed:g}x")
        controls = PlaybackControls(button, slider, dropdown)

        @button.on_click
        def _(_: Any) -> None:
            if self.playing:
                self.pause()
            else:
                self.play()
            self._sync_buttons()

        @slider.on_update
        def _(event: Any) -> None:
            if event.client is None:  # our own playback writing the slider
                return
            if self._run is not None:
                self._seek(float(slider.value), from_gui=True)

        @dropdown.on_update
        def _(_: Any) -> None:
            self.set_speed(float(str(dropdown.value).rstrip("x")))

        with self._lock:
            self._controls.append(controls)
        return controls

    def _configure_slider(self, c: PlaybackControls, run: Run) -> None:
        s = c.time_slider
        step = 0.01 if run.t_end - run.t_start >= 0.5 else 0.001
        s.min = run.t_start
        s.max = max(run.t_end, run.t_start + step)
        s.step = step
        s.value = run.t_start
        s.disabled = False

    def _sync_buttons(self) -> None:
        playing = self.playing
        for c in list(self._controls):
            c.play_button.label = "Pause" if playing else "Play"
            c.play_button.icon = viser.Icon.PLAYER_PAUSE if playing else viser.Icon.PLAYER_PLAY

    # ------------------------------------------------------------ update loop
    def _moving_locked(self, now: float) -> bool:
        """Whether anything animates (so the loop must keep ticking)."""
        if self._paused:
            return False
        if self._playing:
            return True
        if not self.idle_motion:
            return False
        s = self._state
        return (
            (s.hvdc and abs(s.Pw) >= FLOW_MIN_POWER)
            or (s.hvdc and abs(s.Phvdc) >= FLOW_MIN_POWER)
            or abs(s.Pe) >= FLOW_MIN_POWER
            or abs(s.Pline) >= FLOW_MIN_POWER
            or s.fault is not None
            or now < self._fault_hold_until
        )

    def _loop(self) -> None:
        period = 1.0 / self.fps
        last = time.perf_counter()
        last_render = 0.0
        was_playing = False
        while not self._stop.is_set():
            self._wake.clear()
            now = time.perf_counter()
            dt = min(now - last, 0.25)
            last = now
            with self._lock:
                moving = self._moving_locked(now)
                render = moving or self._dirty
                if render:
                    self._advance_locked(dt if moving else 0.0, now, moving)
                    self._dirty = False
                    frame = self._frame_locked(now, moving)
                    self._slider_pending = False
                playing = self._playing
            if render:
                t0 = time.perf_counter()
                try:
                    self._draw(frame)
                except Exception:  # e.g. the nodes were removed or the client left
                    _log.exception("scene: drawing failed; the update loop stops")
                    self._stop.set()
                    break
                self.render_seconds += time.perf_counter() - t0
                self.frames += 1
                last_render = t0
            if playing != was_playing:
                self._sync_buttons()
                if self._run is not None:
                    self._sync_slider(self.time)
                was_playing = playing
            if moving:
                self._stop.wait(max(0.0, last_render + period - time.perf_counter()))
            else:
                self._wake.wait()
                # Coalesce bursts (e.g. a slider drag) to at most fps redraws.
                self._stop.wait(max(0.0, last_render + period - time.perf_counter()))
                last = time.perf_counter()

    def _advance_locked(self, dt: float, now: float, moving: bool) -> None:
        skipped_fault: str | None = None
        motion_dt = dt
        if self._playing and self._run is not None:
            run = self._run
            t_prev = self._playhead
            t_new = min(t_prev + self._speed * dt, run.t_end)
            self._playhead = t_new
            self._state = run.at(t_new)
            skipped_fault = run.fault_between(t_prev, t_new)
            motion_dt = self._speed * dt
            if t_new >= run.t_end:
                self._playing = False
        s = self._state
        fault_now = s.fault or skipped_fault
        if fault_now is not None:
            self._held_fault = fault_now
            self._fault_hold_until = now + FAULT_HOLD_S
        if moving and motion_dt > 0.0:
            pw = max(s.Pw, 0.0) if s.hvdc else 0.0
            self._rotor_angle = (self._rotor_angle + ROTOR_RAD_PER_S_PER_PU * pw * motion_dt) % (
                2.0 * math.pi
            )
            powers = self._path_powers(s)
            step = FLOW_UNITS_PER_S_PER_PU * powers * motion_dt
            lengths = np.array([p.length for p in self._paths])
            self._phases = np.mod(self._phases + step, lengths)
            self._flash_t += dt

    def _path_powers(self, s: SceneState) -> np.ndarray:
        """Signed power (pu) along each flow path, in the path's drawn direction."""
        hv = 1.0 if s.hvdc else 0.0
        per_turbine = hv * s.Pw / len(_TURBINES)
        out = []
        for name in self._path_names:
            if name.startswith("collector"):
                out.append(per_turbine)
            elif name == "x1":
                out.append(hv * s.Pw)
            elif name in ("dc", "x2"):
                out.append(hv * s.Phvdc)
            elif name == "xt":
                out.append(s.Pe)
            else:  # x3
                out.append(s.Pline)
        return np.array(out, dtype=float)

    def _frame_locked(self, now: float, moving: bool) -> dict[str, Any]:
        """Everything the frame draws, computed under the lock (cheap)."""
        s = self._state
        powers = self._path_powers(s)
        fault = s.fault
        if fault is None and now < self._fault_hold_until:
            fault = self._held_fault
        if fault is not None and moving:
            pulse = 0.5 + 0.5 * math.cos(2.0 * math.pi * FAULT_FLASH_HZ * self._flash_t)
            flash_scale = 0.55 + 0.45 * pulse
        else:
            flash_scale = 1.0
        return {
            "state": s,
            "rotor": self._rotor_angle,
            "phases": self._phases.copy(),
            "powers": powers,
            "fault": fault,
            "flash_scale": flash_scale,
            "playhead": self._playhead,
            "sync_slider": self._playing or self._slider_pending,
        }

    def _draw(self, f: dict[str, Any]) -> None:
        s: SceneState = f["state"]
        n = self.nodes
        # Flow markers.
        pos = self._marker_pos
        scale = self._marker_scale
        for k, (path, sl) in enumerate(zip(self._paths, self._path_slices, strict=True)):
            p = f["powers"][k]
            pos[sl] = path.positions(f["phases"][k])
            size = 0.0 if abs(p) < FLOW_MIN_POWER else 0.06 + 0.05 * min(abs(p), 1.5)
            scale[sl] = size
        with self.server.atomic():
            n["hvdc"].visible = s.hvdc
            q = _quat_axis_angle((0.0, 1.0, 0.0), f["rotor"])
            for rotor in self._rotors:
                rotor.wxyz = q
            # Counter-clockwise as seen from the camera (from -y).
            self._sg_rotor.wxyz = _quat_axis_angle((0.0, -1.0, 0.0), s.delta)
            flow = n["flow"]
            flow.batched_positions = pos
            flow.batched_scales = scale
            n["bus_v1"].color = voltage_color(s.V1)
            n["bus_pcc"].color = voltage_color(s.Vm)
            n["bus_sg"].color = voltage_color(s.Vt)
            n["sg_stator"].color = voltage_color(s.Vt)
            n["bus_inf"].color = voltage_color(s.VB)
            n["dc_cable"].color = voltage_color(s.Vdc / VDC_NOMINAL)
            n["label_wind"].text = f"Wind farm\nPw {s.Pw:.2f}  Qw {s.Qw:.2f}\nV1 {s.V1:.3f}"
            n["label_dc"].text = f"DC cable  Vdc {s.Vdc:.3f}"
            n["label_inverter"].text = f"Inverter\nP {s.Phvdc:.2f}  Q {s.Qhvdc:.2f}"
            n["label_pcc"].text = f"PCC  Vm {s.Vm:.3f}"
            n["label_sg"].text = (
                f"Generator  \u03b4 {math.degrees(s.delta):.1f}\u00b0\n"
                f"Pe {s.Pe:.2f}  Qe {s.Qe:.2f}\nVt {s.Vt:.3f}"
            )
            n["label_inf"].text = f"Infinite bus\nVB {s.VB:.3f}\nP {s.Pline:.2f}"
            for loc, (sph, lab) in self._fault_nodes.items():
                on = f["fault"] == loc
                sph.visible = on
                lab.visible = on
                if on:
                    sph.scale = f["flash_scale"]
        if f["sync_slider"] and (
            not self.playing or time.perf_counter() - self._last_gui_sync >= 0.1
        ):
            self._sync_slider(f["playhead"])

    def _sync_slider(self, t: float) -> None:
        """Write the playhead to the time sliders (skipped by their callbacks)."""
        self._last_gui_sync = time.perf_counter()
        for c in list(self._controls):
            c.time_slider.value = round(float(t), 3)
