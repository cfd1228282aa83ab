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

The package holds no physics: the dashboard hands it :class:`SceneState`
snapshots (an operating point) or a whole run (arrays over time) and the scene
only draws them. One daemon thread renders at about ``fps`` frames a second
while something moves and sleeps on an event otherwise.

Modules (each importable on its own; this package re-exports the public names):

``state``
    :class:`SceneState`, :class:`Run`, :func:`voltage_color` (pure data).
``geometry``
    Layout, meshes, quaternions, flow paths and their powers (pure).
``camera``
    :func:`camera_pose` (pure), :func:`set_initial_camera`, :func:`reset_view`
    and :func:`guard_widget_keys` (widget keys do not turn the camera).
``labels``
    Where each label sits and how large it is; its estimated box on screen (pure).
``motion``
    :class:`Motion`: playhead, rotor angle, flow phases, fault flash (pure).
``diagram``
    :class:`Diagram`: the viser nodes and how one frame is drawn on them.
``controls``
    :class:`PlaybackControls`: the Play / Time / Speed GUI handles.
``playback``
    :class:`Playback`: the update thread (advance the motion, draw a frame).
``page``
    :func:`wait_for_page`: a round trip through one browser's message queue.
``system``
    :class:`SystemScene`: the public API tying the above together.

Each module imports only modules listed above it (no cycles); only
``diagram`` writes to viser scene nodes, only ``playback`` owns a thread.

Examples
--------
>>> server = viser.ViserServer(host="127.0.0.1", port=8080)   # doctest: +SKIP
>>> scene = SystemScene(server)                                 # doctest: +SKIP
>>> scene.show_state(SceneState(delta=0.8, Pe=0.5, ...))        # doctest: +SKIP
>>> scene.load_run(res.t, {**res.y, "fault": fault_labels})     # doctest: +SKIP
>>> scene.add_playback_gui(server.gui)                          # doctest: +SKIP
>>> scene.play()                                                # doctest: +SKIP
"""

from owpp_dash.scene import (
    camera,
    controls,
    diagram,
    geometry,
    labels,
    motion,
    page,
    playback,
    state,
    system,
)
from owpp_dash.scene.camera import (
    CAMERA_FOV_DEG,
    CAMERA_LOOK_AT,
    CAMERA_POSITION,
    CAMERA_REF_ASPECT,
    camera_pose,
    guard_widget_keys,
    reset_view,
    set_initial_camera,
)
from owpp_dash.scene.controls import PlaybackControls
from owpp_dash.scene.diagram import MISSING, SG_DIAL_TILT_DEG, Diagram
from owpp_dash.scene.geometry import FLOW_MIN_POWER, FLOW_SPACING
from owpp_dash.scene.labels import LABEL_HEIGHT, LABELS, LEGIBLE_EM_PX, label_boxes
from owpp_dash.scene.motion import (
    FAULT_FLASH_HZ,
    FAULT_HOLD_S,
    FLOW_UNITS_PER_S_PER_PU,
    ROTOR_RAD_PER_S_PER_PU,
    Frame,
    Motion,
)
from owpp_dash.scene.page import PAGE_SYNC_TIMEOUT_S, wait_for_page
from owpp_dash.scene.playback import Playback
from owpp_dash.scene.state import (
    COLOR_HIGH,
    COLOR_LOW,
    COLOR_NOMINAL,
    DEFAULT_STATE,
    FAULT_LOCATIONS,
    FIELD_ALIASES,
    NUMERIC_FIELDS,
    RUN_SERIES_FIELDS,
    VDC_NOMINAL,
    Run,
    SceneInputError,
    SceneState,
    voltage_color,
)
from owpp_dash.scene.system import SystemScene

__all__ = [
    "CAMERA_FOV_DEG",
    "CAMERA_LOOK_AT",
    "CAMERA_POSITION",
    "CAMERA_REF_ASPECT",
    "COLOR_HIGH",
    "COLOR_LOW",
    "COLOR_NOMINAL",
    "DEFAULT_STATE",
    "FAULT_FLASH_HZ",
    "FAULT_HOLD_S",
    "FAULT_LOCATIONS",
    "FIELD_ALIASES",
    "FLOW_MIN_POWER",
    "FLOW_SPACING",
    "FLOW_UNITS_PER_S_PER_PU",
    "LABELS",
    "LABEL_HEIGHT",
    "LEGIBLE_EM_PX",
    "MISSING",
    "NUMERIC_FIELDS",
    "PAGE_SYNC_TIMEOUT_S",
    "ROTOR_RAD_PER_S_PER_PU",
    "RUN_SERIES_FIELDS",
    "SG_DIAL_TILT_DEG",
    "VDC_NOMINAL",
    "Diagram",
    "Frame",
    "Motion",
    "Playback",
    "PlaybackControls",
    "Run",
    "SceneInputError",
    "SceneState",
    "SystemScene",
    "camera",
    "camera_pose",
    "controls",
    "diagram",
    "geometry",
    "guard_widget_keys",
    "label_boxes",
    "labels",
    "motion",
    "page",
    "playback",
    "reset_view",
    "set_initial_camera",
    "state",
    "system",
    "voltage_color",
    "wait_for_page",
]
