"""The diagram's viser scene nodes: building them once and redrawing a :class:`Frame`.

:class:`Diagram` adds every node under a root frame of a viser scene (a
server's ``server.scene`` or one client's ``client.scene``) and keeps the
handles that change; :meth:`Diagram.draw` writes one
:class:`~owpp_dash.scene.motion.Frame` to them. What the labels say and which
colour each bus gets are pure functions (:func:`label_texts`,
:func:`node_colors`).
"""

from __future__ import annotations

import math
import threading
from collections.abc import Sequence
from typing import Any

import numpy as np

from owpp_dash.scene import geometry as g
from owpp_dash.scene.geometry import FlowPath, quat_axis_angle, quat_z_to
from owpp_dash.scene.labels import LABELS, LEGEND_FLOW_XY, LEGEND_SWATCH_X, LEGEND_Y
from owpp_dash.scene.motion import Frame
from owpp_dash.scene.state import COLOR_LIMIT, COLOR_NOMINAL, VDC_NOMINAL, SceneState, voltage_color

__all__ = ["MISSING", "SG_DIAL_TILT_DEG", "Diagram", "label_texts", "node_colors"]

#: Tilt (deg) of the generator's dial towards the camera.
SG_DIAL_TILT_DEG: float = 35.0
_LINE_COLOR = (70, 74, 84)
#: Colour of a converter station when no limit acts on it.
CONVERTER_COLOR = (52, 62, 80)
#: Line a label gets while a limit acts on its equipment.
AT_LIMIT = "at its limit \u26a0"

_MARKER_COLOR = (255, 176, 0)
_FLAT = {"cast_shadow": False, "receive_shadow": False}
_FAULT_SPOTS = (("pcc", (g.X_PCC, -2.2, 0.3)), ("infinite_bus", (g.X_INF, g.Y_LINE, 0.3)))
#: Labels whose text :func:`label_texts` writes on every frame.
_LIVE_LABELS = ("label_wind", "label_dc", "label_inverter", "label_pcc", "label_sg", "label_inf")
#: Shown instead of a number a run does not record (see ``Run``).
MISSING = "\u2014"


def _num(v: float, digits: int) -> str:
    """``v`` with ``digits`` decimals, or :data:`MISSING` when it is not known (NaN)."""
    return MISSING if not math.isfinite(v) else f"{v:.{digits}f}"


def label_texts(s: SceneState) -> dict[str, str]:
    """Text of each live label (keyed by node name) for the state ``s``.

    A quantity that is NaN (a run that does not record it) reads
    :data:`MISSING` rather than a number.
    """
    return {
        "label_wind": f"Wind farm\nPw {_num(s.Pw, 2)}  Qw {_num(s.Qw, 2)}\nV1 {_num(s.V1, 3)}"
                      + _limit_line(s.limit_wind),
        "label_dc": f"DC cable\nVdc {_num(s.Vdc, 3)}" + _limit_line(s.limit_rectifier, "rectifier"),
        "label_inverter": f"Inverter\nP {_num(s.Phvdc, 2)}  Q {_num(s.Qhvdc, 2)}"
                          + _limit_line(s.limit_inverter),
        "label_pcc": f"PCC\nVm {_num(s.Vm, 3)}",
        "label_sg": (
            f"Generator  \u03b4 {_num(math.degrees(s.delta), 1)}\u00b0\n"
            f"Pe {_num(s.Pe, 2)}  Qe {_num(s.Qe, 2)}\nVt {_num(s.Vt, 3)}"
            + _limit_line(s.limit_generator, "exciter")
        ),
        "label_inf": f"Infinite bus\nVB {_num(s.VB, 3)}\nP {_num(s.Pline, 2)}",
    }


def _limit_line(flag: float, what: str = "") -> str:
    """The label's extra line while a limit acts (``flag`` 1), else nothing."""
    if not flag > 0.5:
        return ""
    return "\n" + (f"{what} {AT_LIMIT}" if what else AT_LIMIT)


def node_colors(s: SceneState) -> dict[str, tuple[int, int, int]]:
    """RGB of each voltage-coloured node (keyed by node name) for the state ``s``.

    Buses by their voltage magnitude, the generator's stator ring by ``Vt``
    and the DC cable by ``Vdc`` relative to :data:`VDC_NOMINAL`; the stator
    ring and the converter stations glow in :data:`COLOR_LIMIT` while a limit
    acts on them (the exciter's ceiling or a clipped command).
    """
    def glow(flag: float, rgb: tuple[int, int, int]) -> tuple[int, int, int]:
        return COLOR_LIMIT if flag > 0.5 else rgb

    return {
        "rectifier": glow(s.limit_rectifier, CONVERTER_COLOR),
        "inverter": glow(s.limit_inverter, CONVERTER_COLOR),
        "bus_v1": voltage_color(s.V1),
        "bus_pcc": voltage_color(s.Vm),
        "bus_sg": voltage_color(s.Vt),
        "sg_stator": glow(s.limit_generator, voltage_color(s.Vt)),
        "bus_inf": voltage_color(s.VB),
        "dc_cable": voltage_color(s.Vdc / VDC_NOMINAL),
    }


class _Builder:
    """Shorthands for adding nodes to a scene, and the dict of kept handles."""

    def __init__(self, api: Any, root: str, label_size: str = "scene") -> None:
        self.api = api
        self.label_size = label_size
        self.r = root
        self.ac = f"{root}/ac"
        self.hv = f"{root}/hvdc"
        self.nodes: dict[str, Any] = {}

    def keep(self, name: str, handle: Any) -> Any:
        self.nodes[name] = handle
        return handle

    def cyl(self, name: str, p0: Sequence[float], p1: Sequence[float], radius: float = 0.04,
            color: tuple[int, int, int] = _LINE_COLOR) -> Any:
        a = np.asarray(p0, dtype=float)
        b = np.asarray(p1, dtype=float)
        return self.api.add_cylinder(
            name, radius=radius, height=float(np.linalg.norm(b - a)), color=color,
            radial_segments=12, wxyz=quat_z_to(b - a), position=0.5 * (a + b), **_FLAT)

    def bus(self, name: str, x: float, y0: float, y1: float, w: float = 0.16) -> Any:
        return self.api.add_box(name, color=COLOR_NOMINAL, dimensions=(w, y1 - y0, 0.16),
                                position=(x, 0.5 * (y0 + y1), g.Z_LINE), **_FLAT)



def _add_ground(b: _Builder) -> None:
    """Sea under the offshore part, land under the onshore part."""
    depth, yc = g.Y_MAX - g.Y_MIN, 0.5 * (g.Y_MAX + g.Y_MIN)
    b.api.add_box(f"{b.hv}/sea", color=(110, 160, 215), dimensions=(g.COAST_X - g.X_MIN, depth, 0.02),
                  position=(0.5 * (g.COAST_X + g.X_MIN), yc, -0.02), **_FLAT)
    b.api.add_box(f"{b.r}/land", color=(196, 208, 182), dimensions=(g.X_MAX - g.COAST_X, depth, 0.02),
                  position=(0.5 * (g.X_MAX + g.COAST_X), yc, -0.02), **_FLAT)


def _add_wind_farm(b: _Builder) -> list[Any]:
    """Turbines, their collector cables, the V1 bus and X1; returns the rotor frames."""
    api, hv = b.api, b.hv
    rotors = []
    for k, (x, y) in enumerate(g.TURBINES):
        base = f"{hv}/wind/t{k}"
        api.add_cylinder(f"{base}/tower", radius=0.05, height=g.TOWER_H, color=(235, 235, 235),
                         position=(x, y, 0.5 * g.TOWER_H), radial_segments=10)
        api.add_box(f"{base}/nacelle", color=(225, 225, 225), dimensions=(0.14, 0.3, 0.14),
                    position=(x, y, g.TOWER_H + 0.05))
        rotors.append(api.add_frame(f"{base}/rotor", show_axes=False,
                                    position=(x, y - 0.2, g.TOWER_H + 0.05)))
        api.add_icosphere(f"{base}/rotor/hub", radius=0.07, color=(200, 200, 205))
        for j in range(3):
            ang = 2.0 * math.pi * j / 3.0
            api.add_box(
                f"{base}/rotor/blade{j}", color=(250, 250, 250),
                dimensions=(0.08, 0.025, g.BLADE_L), wxyz=quat_axis_angle((0, -1, 0), ang),
                position=(0.5 * g.BLADE_L * math.cos(ang + math.pi / 2), 0.0,
                          0.5 * g.BLADE_L * math.sin(ang + math.pi / 2)),
            )
        b.cyl(f"{hv}/wind/collector{k}", (x, y, g.Z_LINE), (g.X_V1, y, g.Z_LINE), 0.03)
    b.keep("bus_v1", b.bus(f"{hv}/bus_v1", g.X_V1, -1.3, 1.7))
    b.cyl(f"{hv}/x1", (g.X_V1, g.Y_HVDC, g.Z_LINE), (g.RECT[0] - 0.45, g.Y_HVDC, g.Z_LINE))
    return rotors


def _add_hvdc_link(b: _Builder) -> None:
    """The two converter stations (a box with the VSC diagonal), the DC cable and X2."""
    api, hv = b.api, b.hv
    for name, (x, y) in (("rectifier", g.RECT), ("inverter", g.INV)):
        b.keep(name, api.add_box(f"{hv}/{name}", color=CONVERTER_COLOR, dimensions=(0.9, 0.9, 0.9),
                                 position=(x, y, 0.45)))
        api.add_line_segments(
            f"{hv}/{name}_diag",
            points=np.array([[[x - 0.42, y - 0.46, 0.03], [x + 0.42, y - 0.46, 0.87]]]),
            colors=(240, 240, 240), thickness=0.035,
        )
    b.keep("dc_cable", b.cyl(f"{hv}/dc_cable", (g.RECT[0] + 0.45, g.Y_HVDC, 0.3),
                             (g.INV[0] - 0.45, g.Y_HVDC, 0.3), 0.075, COLOR_NOMINAL))
    b.cyl(f"{hv}/x2", (g.INV[0] + 0.45, g.Y_HVDC, g.Z_LINE), (g.X_PCC, g.Y_HVDC, g.Z_LINE))


def _add_onshore(b: _Builder) -> None:
    """The PCC bus, the transformer Xt (two coils), the SG bus and the SG's lead."""
    api, ac, z, ysg = b.api, b.ac, g.Z_LINE, g.Y_SG
    b.keep("bus_pcc", b.bus(f"{ac}/bus_pcc", g.X_PCC, -1.8, 2.2, w=0.2))
    b.cyl(f"{ac}/xt_in", (g.X_PCC, ysg, z), (g.XT[0] - 0.5, ysg, z))
    b.cyl(f"{ac}/xt_out", (g.XT[0] + 0.5, ysg, z), (g.X_SGBUS, ysg, z))
    ring_v, ring_f = g.torus_mesh(0.32, 0.045)
    for k, dx in enumerate((-0.2, 0.2)):
        api.add_mesh_simple(f"{ac}/xt_coil{k}", ring_v, ring_f, color=(160, 110, 40),
                            position=(g.XT[0] + dx, g.XT[1], 0.45), cast_shadow=False)
    b.cyl(f"{ac}/xt_stem", (g.XT[0] - 0.5, ysg, z), (g.XT[0] - 0.5, ysg, 0.45), 0.03)
    b.cyl(f"{ac}/xt_stem2", (g.XT[0] + 0.5, ysg, z), (g.XT[0] + 0.5, ysg, 0.45), 0.03)
    b.keep("bus_sg", b.bus(f"{ac}/bus_sg", g.X_SGBUS, ysg - 0.7, ysg + 0.7))
    b.cyl(f"{ac}/sg_lead", (g.X_SGBUS, ysg, z), (g.SG[0] - 0.75, ysg, z))


def _add_generator(b: _Builder) -> None:
    """The SG: a dial tilted towards the camera, its stator ring coloured by Vt,
    a rotor needle at delta (0 = the infinite bus)."""
    api, ac, (x, y) = b.api, b.ac, g.SG
    api.add_box(f"{ac}/sg_pedestal", color=(120, 124, 132), dimensions=(0.9, 0.5, 0.1),
                position=(x, y, 0.05))
    b.cyl(f"{ac}/sg_post", (x, y, 0.05), (x, y, 0.5), 0.06, (120, 124, 132))
    sg = f"{ac}/sg"
    api.add_frame(sg, show_axes=False, position=(x, y, 0.95),
                  wxyz=quat_axis_angle((1, 0, 0), -math.radians(SG_DIAL_TILT_DEG)))
    sg_v, sg_f = g.torus_mesh(0.7, 0.08, 48, 12)
    b.keep("sg_stator", api.add_mesh_simple(f"{sg}/stator", sg_v, sg_f, color=COLOR_NOMINAL))
    api.add_cylinder(f"{sg}/disc", radius=0.62, height=0.1, color=(232, 234, 238),
                     wxyz=quat_axis_angle((1, 0, 0), math.pi / 2), radial_segments=40)
    for k in range(12):
        ang = math.radians(30.0 * k)
        long = k % 3 == 0
        rr = 0.55 if long else 0.57
        api.add_box(f"{sg}/tick{k}", color=(90, 90, 100) if k else (20, 20, 20),
                    dimensions=(0.12 if long else 0.07, 0.02, 0.025),
                    wxyz=quat_axis_angle((0, -1, 0), ang),
                    position=(rr * math.cos(ang), -0.06, rr * math.sin(ang)))
    b.keep("sg_rotor", api.add_frame(f"{sg}/rotor", show_axes=False, position=(0.0, -0.08, 0.0)))
    api.add_box(f"{sg}/rotor/needle", color=(210, 30, 30), dimensions=(0.5, 0.03, 0.07),
                position=(0.25, 0.0, 0.0))
    api.add_box(f"{sg}/rotor/pole", color=(60, 60, 70), dimensions=(0.16, 0.03, 0.16),
                position=(-0.06, 0.0, 0.0))


def _add_grid(b: _Builder) -> None:
    """The line X3 and the infinite bus (a grid symbol: hatched pylon)."""
    ac = b.ac
    b.cyl(f"{ac}/x3", (g.X_PCC, g.Y_LINE, g.Z_LINE), (g.X_INF, g.Y_LINE, g.Z_LINE))
    b.keep("bus_inf", b.bus(f"{ac}/bus_inf", g.X_INF, g.Y_LINE - 0.8, g.Y_LINE + 0.8, w=0.3))
    b.api.add_line_segments(f"{ac}/grid_symbol", points=g.grid_symbol_segments(),
                            colors=(90, 90, 100), thickness=0.03)


def _add_faults(b: _Builder) -> dict[str, Any]:
    """A hidden burst sphere at each fault location (its "FAULT" label is in LABELS)."""
    out = {}
    for loc, pos in _FAULT_SPOTS:
        out[loc] = b.keep(f"fault_{loc}", b.api.add_icosphere(
            f"{b.r}/fault_{loc}", radius=0.4, color=(255, 150, 0), opacity=0.75, position=pos,
            visible=False, **_FLAT))
    return out


HIDDEN_HINT = "3D diagram hidden:\ntoo narrow here.\nTick Large 3D\ndiagram to see it."
"""What the 3D view says where the diagram is hidden (see ``SystemScene.visible``): lines of
 at most 18 characters, about 130 px, to fit the 150 px gap at 1280x720."""
SCREEN_LABEL_SCALE = 1.25
"""viser's ``font_screen_scale`` of the labels in ``label_size="screen"`` mode: an em of about
13.5 CSS px, above :data:`~owpp_dash.scene.labels.LEGIBLE_EM_PX` (1.0 draws 10.7-11.4 px)."""


def _add_labels(b: _Builder) -> None:
    """Every label of :data:`~owpp_dash.scene.labels.LABELS` (live ones empty until the
    first draw), and the legend's swatches and flow marker."""
    groups = {"root": b.r, "ac": b.ac, "hvdc": b.hv}
    for name, spec in LABELS.items():
        live = name in _LIVE_LABELS
        fault = name.startswith("fault_")
        size = ({"font_size_mode": "scene", "font_scene_height": spec.height}
                if b.label_size == "scene" else
                {"font_size_mode": "screen", "font_screen_scale": SCREEN_LABEL_SCALE})
        handle = b.api.add_label(
            f"{groups[spec.group]}/{name}", "" if live else spec.sample, position=spec.position,
            anchor=spec.anchor,  # type: ignore[arg-type]
            visible=not fault, **size)
        b.keep(name, handle)
    for k, (v, x) in enumerate(zip((0.9, 1.0, 1.1), LEGEND_SWATCH_X, strict=True)):
        b.api.add_box(f"{b.r}/legend/v{k}", color=voltage_color(v), dimensions=(0.3, 0.3, 0.06),
                      position=(x, LEGEND_Y, 0.03), **_FLAT)
    b.api.add_icosphere(f"{b.r}/legend/flow", radius=0.11, color=_MARKER_COLOR,
                        position=(*LEGEND_FLOW_XY, 0.1), **_FLAT)


class Diagram:
    """The diagram's nodes in one viser scene, and how a frame is drawn on them.

    Parameters
    ----------
    api : viser.SceneApi
        ``server.scene`` or ``client.scene``.
    root : str
        Scene-tree name of the diagram's root frame (e.g. ``"/diagram"``).
    label_size : {"scene", "screen"}
        How the labels are sized (see :class:`~owpp_dash.scene.system.SystemScene`).
    build : bool
        Add the nodes now; otherwise on the first :meth:`build` (or :meth:`draw`).

    Attributes
    ----------
    nodes : dict of str to handle
        The handles a frame updates, plus ``"root"`` and ``"hvdc"`` (the
        frame holding the offshore part) and ``"flow"`` (all flow markers,
        one batched mesh). Empty until the nodes are built; the same dict
        object then holds them.
    paths : list of FlowPath
        The flow paths, in the order of :attr:`path_names`.
    path_names : tuple of str
    """

    def __init__(self, api: Any, root: str, label_size: str = "scene", *,
                 build: bool = True) -> None:
        if label_size not in ("scene", "screen"):
            raise ValueError(f"label_size must be 'scene' or 'screen', got {label_size!r}")
        self.api = api
        self.root = root
        self.label_size = label_size
        self.nodes: dict[str, Any] = {}
        self.rotors: list[Any] = []
        self.fault_nodes: dict[str, Any] = {}
        self._lock = threading.Lock()
        self._built = False
        paths = g.flow_path_points()
        self.path_names = tuple(name for name, _ in paths)
        self.paths = [FlowPath(pts, g.FLOW_SPACING) for _, pts in paths]
        bounds = np.cumsum([0] + [p.n for p in self.paths])
        self.path_slices = [slice(int(a), int(z)) for a, z in zip(bounds[:-1], bounds[1:], strict=True)]
        self._marker_pos = np.concatenate([p.positions(0.0) for p in self.paths])
        self._marker_scale = np.zeros(int(bounds[-1]))
        if build:
            self.build()

    @property
    def built(self) -> bool:
        """Whether the nodes have been added to the scene."""
        return self._built

    def build(self) -> None:
        """Add every node to the scene (once: later calls do nothing; thread-safe)."""
        with self._lock:
            if self._built:
                return
            api, root = self.api, self.root
            b = _Builder(api, root, self.label_size)
            b.nodes = self.nodes
            b.keep("root", api.add_frame(root, show_axes=False))
            b.keep("hvdc", api.add_frame(b.hv, show_axes=False))
            _add_ground(b)
            self.rotors = _add_wind_farm(b)
            _add_hvdc_link(b)
            _add_onshore(b)
            _add_generator(b)
            _add_grid(b)
            self._add_flow_markers(api, root)
            self.fault_nodes = _add_faults(b)
            _add_labels(b)
            self._built = True

    def _add_flow_markers(self, api: Any, root: str) -> None:
        """One batched mesh for the markers of all paths (one update per frame)."""
        n_markers = self._marker_pos.shape[0]
        dot_v, dot_f = g.icosphere_mesh()
        self.nodes["flow"] = api.add_batched_meshes_simple(
            f"{root}/flow", dot_v, dot_f,
            batched_wxyzs=np.tile([1.0, 0.0, 0.0, 0.0], (n_markers, 1)),
            batched_positions=self._marker_pos, batched_scales=self._marker_scale,
            batched_colors=_MARKER_COLOR, lod="off", **_FLAT,
        )

    def draw(self, f: Frame, atomic: Any) -> None:
        """Write a frame to the nodes inside ``atomic()`` (the server's or client's).

        Builds the nodes first if they are not there yet. Raises whatever
        viser raises when the nodes were removed or the client left; the
        caller decides what to do then.
        """
        self.build()
        s = f.state
        n = self.nodes
        for path, sl, phase, p in zip(self.paths, self.path_slices, f.phases, f.powers, strict=True):
            self._marker_pos[sl] = path.positions(phase)
            self._marker_scale[sl] = g.marker_size(p)
        with atomic():
            n["hvdc"].visible = s.hvdc
            q = quat_axis_angle((0.0, 1.0, 0.0), f.rotor)
            for rotor in self.rotors:
                rotor.wxyz = q
            # Counter-clockwise as seen from the camera (from -y).
            n["sg_rotor"].wxyz = quat_axis_angle((0.0, -1.0, 0.0), s.delta)
            n["flow"].batched_positions = self._marker_pos
            n["flow"].batched_scales = self._marker_scale
            for name, rgb in node_colors(s).items():
                n[name].color = rgb
            for name, text in label_texts(s).items():
                n[name].text = text
            for loc, sph in self.fault_nodes.items():
                on = f.fault == loc
                sph.visible = on
                n[f"fault_{loc}_label"].visible = on
                if on:
                    sph.scale = f.flash_scale
