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
from collections.abc import Sequence
from typing import Any

import numpy as np

from owpp_dash.scene import geometry as g
from owpp_dash.scene.geometry import FlowPath, quat_axis_angle, quat_z_to
from owpp_dash.scene.motion import Frame
from owpp_dash.scene.state import COLOR_NOMINAL, VDC_NOMINAL, SceneState, voltage_color

__all__ = ["SG_DIAL_TILT_DEG", "Diagram", "label_texts", "node_colors"]

#: Tilt (deg) of the generator's dial towards the camera.
SG_DIAL_TILT_DEG: float = 35.0
_LINE_COLOR = (70, 74, 84)
_MARKER_COLOR = (255, 176, 0)
_FLAT = {"cast_shadow": False, "receive_shadow": False}
_FAULT_SPOTS = (("pcc", (g.X_PCC, -2.2, 0.3)), ("infinite_bus", (g.X_INF, g.Y_LINE - 1.15, 0.3)))


def label_texts(s: SceneState) -> dict[str, str]:
    """Text of each live label (keyed by node name) for the state ``s``."""
    return {
        "label_wind": f"Wind farm\nPw {s.Pw:.2f}  Qw {s.Qw:.2f}\nV1 {s.V1:.3f}",
        "label_dc": f"DC cable  Vdc {s.Vdc:.3f}",
        "label_inverter": f"Inverter\nP {s.Phvdc:.2f}  Q {s.Qhvdc:.2f}",
        "label_pcc": f"PCC  Vm {s.Vm:.3f}",
        "label_sg": (
            f"Generator  \u03b4 {math.degrees(s.delta):.1f}\u00b0\n"
            f"Pe {s.Pe:.2f}  Qe {s.Qe:.2f}\nVt {s.Vt:.3f}"
        ),
        "label_inf": f"Infinite bus\nVB {s.VB:.3f}\nP {s.Pline:.2f}",
    }


def node_colors(s: SceneState) -> dict[str, tuple[int, int, int]]:
    """RGB of each voltage-coloured node (keyed by node name) for the state ``s``.

    Buses by their voltage magnitude, the generator's stator ring by ``Vt``
    and the DC cable by ``Vdc`` relative to :data:`VDC_NOMINAL`.
    """
    return {
        "bus_v1": voltage_color(s.V1),
        "bus_pcc": voltage_color(s.Vm),
        "bus_sg": voltage_color(s.Vt),
        "sg_stator": voltage_color(s.Vt),
        "bus_inf": voltage_color(s.VB),
        "dc_cable": voltage_color(s.Vdc / VDC_NOMINAL),
    }


class _Builder:
    """Shorthands for adding nodes to a scene, and the dict of kept handles."""

    def __init__(self, api: Any, root: str) -> None:
        self.api = api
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

    def label(self, name: str, text: str, pos: Sequence[float], scale: float = 1.1,
              anchor: str = "bottom-center") -> Any:
        return self.api.add_label(name, text, position=tuple(pos), font_screen_scale=scale,
                                  anchor=anchor)  # type: ignore[arg-type]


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
        api.add_box(f"{hv}/{name}", color=(52, 62, 80), dimensions=(0.9, 0.9, 0.9),
                    position=(x, y, 0.45))
        api.add_line_segments(
            f"{hv}/{name}_diag",
            points=np.array([[[x - 0.42, y - 0.46, 0.03], [x + 0.42, y - 0.46, 0.87]]]),
            colors=(240, 240, 240), thickness=0.035,
        )
    b.keep("label_rectifier", b.label(f"{hv}/label_rectifier", "Rectifier",
                                      (g.RECT[0], g.RECT[1], 1.0)))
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


def _add_faults(b: _Builder) -> dict[str, tuple[Any, Any]]:
    """A hidden burst sphere and "FAULT" label at each fault location."""
    out = {}
    for loc, pos in _FAULT_SPOTS:
        sph = b.api.add_icosphere(f"{b.r}/fault_{loc}", radius=0.4, color=(255, 150, 0),
                                  opacity=0.75, position=pos, visible=False, **_FLAT)
        lab = b.api.add_label(f"{b.r}/fault_{loc}_label", "FAULT",
                              position=(pos[0], pos[1], pos[2] + 0.5), font_screen_scale=1.2,
                              anchor="bottom-center", visible=False)
        out[loc] = (sph, lab)
        b.nodes[f"fault_{loc}"] = sph
    return out


def _add_labels(b: _Builder) -> None:
    """The live labels (empty until the first draw), the legend and the reactances' names."""
    hv, ac, r = b.hv, b.ac, b.r
    x_wind = 0.5 * (g.TURBINES[0][0] + g.TURBINES[1][0])
    b.keep("label_wind", b.label(f"{hv}/label_wind", "", (x_wind, 1.6, g.TOWER_H + 0.75)))
    b.keep("label_dc", b.label(f"{hv}/label_dc", "", (0.5 * (g.RECT[0] + g.INV[0]), g.Y_HVDC, 0.45)))
    b.keep("label_inverter", b.label(f"{hv}/label_inverter", "", (g.INV[0], g.INV[1], 1.0)))
    b.keep("label_pcc", b.label(f"{ac}/label_pcc", "", (g.X_PCC, 2.2, 0.3)))
    b.keep("label_sg", b.label(f"{ac}/label_sg", "", (g.SG[0], g.SG[1], 1.65)))
    # Legend on the front edge of the land: bus colours and flow markers.
    lx, ly = g.X_MIN + 1.6, g.Y_MIN + 0.5
    b.label(f"{r}/legend/title", "bus |V|", (lx, ly, 0.05), 0.8, "center-right")
    for k, (v, text) in enumerate(((0.9, "0.9"), (1.0, "1.0"), (1.1, "1.1 pu"))):
        x = lx + 0.35 + 0.9 * k
        b.api.add_box(f"{r}/legend/v{k}", color=voltage_color(v), dimensions=(0.3, 0.3, 0.06),
                      position=(x, ly, 0.03), **_FLAT)
        b.label(f"{r}/legend/v{k}_text", text, (x + 0.2, ly, 0.05), 0.8, "center-left")
    b.api.add_icosphere(f"{r}/legend/flow", radius=0.11, color=_MARKER_COLOR,
                        position=(lx + 3.4, ly, 0.1), **_FLAT)
    b.label(f"{r}/legend/flow_text", "power flow (speed \u221d P)", (lx + 3.6, ly, 0.05), 0.8,
            "center-left")
    for name, pos in (("X1", (0.5 * (g.X_V1 + g.RECT[0] - 0.45), g.Y_HVDC - 0.15, g.Z_LINE)),
                      ("X2", (0.5 * (g.INV[0] + 0.45 + g.X_PCC), g.Y_HVDC - 0.15, g.Z_LINE)),
                      ("Xt", (g.XT[0], g.Y_SG - 0.2, 0.0)),
                      ("X3", (0.5 * (g.X_PCC + g.X_INF), g.Y_LINE - 0.15, g.Z_LINE))):
        b.label(f"{r}/name_{name}", name, pos, 0.8, "top-center")
    b.keep("label_inf", b.label(f"{ac}/label_inf", "", (g.X_INF + 0.7, g.Y_LINE, 1.45)))


class Diagram:
    """The diagram's nodes in one viser scene, and how a frame is drawn on them.

    Parameters
    ----------
    api : viser.SceneApi
        ``server.scene`` or ``client.scene``.
    root : str
        Scene-tree name of the diagram's root frame (e.g. ``"/diagram"``).

    Attributes
    ----------
    nodes : dict of str to handle
        The handles a frame updates, plus ``"root"`` and ``"hvdc"`` (the
        frame holding the offshore part) and ``"flow"`` (all flow markers,
        one batched mesh).
    paths : list of FlowPath
        The flow paths, in the order of :attr:`path_names`.
    path_names : tuple of str
    """

    def __init__(self, api: Any, root: str) -> None:
        b = _Builder(api, root)
        b.keep("root", api.add_frame(root, show_axes=False))
        b.keep("hvdc", api.add_frame(b.hv, show_axes=False))
        _add_ground(b)
        self.rotors = _add_wind_farm(b)
        _add_hvdc_link(b)
        _add_onshore(b)
        _add_generator(b)
        _add_grid(b)
        self.nodes = b.nodes
        self._add_flow_markers(api, root)
        self.fault_nodes = _add_faults(b)
        _add_labels(b)

    def _add_flow_markers(self, api: Any, root: str) -> None:
        """One batched mesh for the markers of all paths (one update per frame)."""
        paths = g.flow_path_points()
        self.path_names = tuple(name for name, _ in paths)
        self.paths = [FlowPath(pts, g.FLOW_SPACING) for _, pts in paths]
        bounds = np.cumsum([0] + [p.n for p in self.paths])
        self.path_slices = [slice(int(a), int(z)) for a, z in zip(bounds[:-1], bounds[1:], strict=True)]
        n_markers = int(bounds[-1])
        self._marker_pos = np.concatenate([p.positions(0.0) for p in self.paths])
        self._marker_scale = np.zeros(n_markers)
        dot_v, dot_f = g.icosphere_mesh()
        self.nodes["flow"] = api.add_batched_meshes_simple(
            f"{root}/flow", dot_v, dot_f,
            batched_wxyzs=np.tile([1.0, 0.0, 0.0, 0.0], (n_markers, 1)),
            batched_positions=self._marker_pos, batched_scales=self._marker_scale,
            batched_colors=_MARKER_COLOR, lod="off", **_FLAT,
        )

    def draw(self, f: Frame, atomic: Any) -> None:
        """Write a frame to the nodes inside ``atomic()`` (the server's or client's).

        Raises whatever viser raises when the nodes were removed or the
        client left; the caller decides what to do then.
        """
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
            for loc, (sph, lab) in self.fault_nodes.items():
                on = f.fault == loc
                sph.visible = on
                lab.visible = on
                if on:
                    sph.scale = f.flash_scale
