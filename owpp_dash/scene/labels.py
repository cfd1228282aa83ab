"""Where the diagram's text labels sit, how large they are, and their boxes on screen (pure).

Every label is a :class:`LabelSpec`: a 3D anchor point, which corner of the
text block sits on it, and a font size in scene units. The labels are sized in
the scene (viser's ``font_size_mode="scene"``), not on the screen: viser's
"screen" labels keep a constant em of ``12 * scale`` CSS px
(``label/LabelRenderer.tsx``) while the diagram shrinks with its canvas, so
they collide in any canvas smaller than the one they were laid out for. Sized
in the scene, text and diagram scale together: labels apart in one framing
are apart in all, and zooming in (or a larger canvas) enlarges them.

:func:`label_boxes` projects each anchor with the diagram's own camera
(:func:`~owpp_dash.scene.camera.camera_pose`) and estimates the text block
from its longest line and its number of lines, so that a unit test can check
the layout without a browser; the browser test checks what is actually drawn.

Legibility rule: in a 1280 x 720 canvas with the diagram framed, every
label's em is at least :data:`LEGIBLE_EM_PX` (13 CSS px, the size of the
page's own GUI text; a line about 15 px). Smaller canvases shrink the text in
proportion (about 11 px at 1024 x 768): the dashboard should give the diagram
a canvas of at least 1024 px width, or let it be enlarged.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from owpp_dash.scene import geometry as g
from owpp_dash.scene.camera import CAMERA_FOV_DEG, camera_pose

__all__ = [
    "LABELS",
    "LABEL_HEIGHT",
    "LEGEND_FLOW_XY",
    "LEGEND_SWATCH_X",
    "LEGEND_Y",
    "LEGIBLE_EM_PX",
    "LabelSpec",
    "boxes_overlap",
    "label_boxes",
    "project",
]

#: Font size (em) of every label, scene units (viser's ``font_scene_height``).
LABEL_HEIGHT: float = 0.28
#: Legibility rule: in a 1280 x 720 canvas with the diagram framed, every
#: label's em is at least this many CSS px (a line about 1.17 em tall).
LEGIBLE_EM_PX: float = 13.0
#: Conservative text metrics for the estimate, in em: advance of an average
#: character (DejaVu Sans, the widest of viser's font stack here), line
#: height, and viser's background padding (0.2 line height in total).
_CHAR_EM = 0.64
_LINE_EM = 1.17
_PAD_LINES = 0.2


@dataclass(frozen=True)
class LabelSpec:
    """One label of the diagram.

    Attributes
    ----------
    group : {"root", "ac", "hvdc"}
        The frame it hangs from (``hvdc`` labels hide with the offshore part).
    position : tuple of float
        Anchor point, scene units.
    anchor : str
        viser anchor: which point of the text block sits on ``position``.
    height : float
        Font size (em), scene units: viser's ``font_scene_height``. The text
        scales with the diagram, so labels apart in one framing stay apart in
        every framing, and grow when the diagram is zoomed or enlarged.
    sample : str
        The widest text the label shows (live labels: typical values), for
        the layout estimate.
    """

    group: str
    position: tuple[float, float, float]
    anchor: str
    height: float
    sample: str


_X_WIND = 0.5 * (g.TURBINES[0][0] + g.TURBINES[1][0])
_LX, _LY = g.X_MIN + 1.3, g.Y_MIN + 0.45
_LROW = 0.95
"""Depth between the legend's two rows, scene units (apart at 13.5 px labels on an 800 px canvas)."""
_S = LABEL_HEIGHT

#: Every label, by node name (the live ones carry the names
#: :func:`~owpp_dash.scene.diagram.label_texts` fills).
LABELS: dict[str, LabelSpec] = {
    "label_wind": LabelSpec("hvdc", (_X_WIND, 1.6, g.TOWER_H + 0.75), "bottom-center", _S,
                            "Wind farm\nPw 0.90  Qw 0.10\nV1 1.000"),
    "label_rectifier": LabelSpec("hvdc", (g.RECT[0], g.RECT[1] + 0.45, 0.95), "bottom-center", _S,
                                 "Rectifier"),
    "label_dc": LabelSpec("hvdc", (0.5 * (g.RECT[0] + g.INV[0]), g.Y_HVDC - 0.35, 0.0),
                          "top-center", _S, "DC cable\nVdc 2.000"),
    "label_inverter": LabelSpec("hvdc", (g.INV[0], g.INV[1] + 0.45, 0.95), "bottom-center", _S,
                                "Inverter\nP 0.90  Q 0.10"),
    "label_pcc": LabelSpec("ac", (g.X_PCC - 0.3, -1.55, g.Z_LINE), "center-right", _S,
                           "PCC\nVm 1.000"),
    "label_sg": LabelSpec("ac", (g.SG[0], g.SG[1], 1.65), "bottom-center", _S,
                          "Generator  \u03b4 43.0\u00b0\nPe 0.50  Qe 0.15\nVt 1.000"),
    "label_inf": LabelSpec("ac", (g.X_INF + 0.35, g.Y_LINE - 0.95, 0.0), "top-center", _S,
                           "Infinite bus\nVB 1.000\nP 1.40"),
    "name_X1": LabelSpec("root", (0.5 * (g.X_V1 + g.RECT[0] - 0.45), g.Y_HVDC - 0.15, g.Z_LINE),
                         "top-center", _S, "X1"),
    "name_X2": LabelSpec("root", (0.5 * (g.INV[0] + 0.45 + g.X_PCC), g.Y_HVDC - 0.15, g.Z_LINE),
                         "top-center", _S, "X2"),
    "name_Xt": LabelSpec("root", (g.XT[0], g.Y_SG - 0.35, 0.0), "top-center", _S, "Xt"),
    "name_X3": LabelSpec("root", (0.5 * (g.X_PCC + g.X_INF), g.Y_LINE - 0.15, g.Z_LINE),
                         "top-center", _S, "X3"),
    "fault_pcc_label": LabelSpec("root", (g.X_PCC + 0.75, -2.05, 0.75), "bottom-center", _S,
                                 "FAULT"),
    "fault_infinite_bus_label": LabelSpec("root", (g.X_INF + 0.7, g.Y_LINE, 1.5),
                                          "bottom-center", _S, "FAULT"),
    # Legend along the front edge of the sea: bus colours and flow markers.
    "legend/title": LabelSpec("root", (_LX, _LY, 0.05), "center-right", _S, "bus |V|"),
    "legend/v0_text": LabelSpec("root", (_LX + 0.55, _LY, 0.05), "center-left", _S, "0.9"),
    "legend/v1_text": LabelSpec("root", (_LX + 1.75, _LY, 0.05), "center-left", _S, "1.0"),
    "legend/v2_text": LabelSpec("root", (_LX + 2.95, _LY, 0.05), "center-left", _S, "1.1 pu"),
    "legend/flow_text": LabelSpec("root", (_LX + 0.55, _LY - _LROW, 0.05), "center-left", _S,
                                  "power flow (speed \u221d P)"),
}

#: x of the legend's colour swatches and of its flow marker (scene units).
LEGEND_SWATCH_X: tuple[float, float, float] = (_LX + 0.35, _LX + 1.55, _LX + 2.75)
LEGEND_FLOW_XY: tuple[float, float] = (_LX + 0.35, _LY - _LROW)
LEGEND_Y: float = _LY


def project(points: np.ndarray, width: float, height: float, *,
            with_scale: bool = False) -> Any:
    """Screen position (CSS px, origin top left) of scene points seen by the diagram's camera.

    Parameters
    ----------
    points : numpy.ndarray, shape (n, 3)
        Scene points.
    width, height : float
        Viewport size, CSS px; the camera is :func:`camera_pose` for their aspect,
        z up, vertical field of view :data:`CAMERA_FOV_DEG`.

    with_scale : bool, optional
        Also return the CSS px per scene unit at each point's depth (the size
        on screen of a billboard one unit high there).

    Returns
    -------
    numpy.ndarray, shape (n, 2)
        Or ``(positions, px_per_unit)``, the latter of shape (n,).
    """
    pos, look = camera_pose(width / height)
    f = look - pos
    f = f / np.linalg.norm(f)
    r = np.cross(f, (0.0, 0.0, 1.0))
    r = r / np.linalg.norm(r)
    u = np.cross(r, f)
    d = np.asarray(points, dtype=float).reshape(-1, 3) - pos
    t = math.tan(math.radians(CAMERA_FOV_DEG) / 2.0)
    zc = d @ f
    x_ndc = (d @ r) / (zc * t * width / height)
    y_ndc = (d @ u) / (zc * t)
    xy = np.stack([(x_ndc + 1.0) * 0.5 * width, (1.0 - y_ndc) * 0.5 * height], axis=-1)
    if with_scale:
        return xy, height / (2.0 * zc * t)
    return xy


def _block(text: str, em: float) -> tuple[float, float, float]:
    """(width, height, padding) of a label's text block, CSS px, for an em of ``em`` px (estimate)."""
    lines = text.split("\n")
    line = _LINE_EM * em
    return _CHAR_EM * em * max(len(s) for s in lines), line * len(lines), _PAD_LINES * line


def label_boxes(
    width: float, height: float, texts: Mapping[str, str] | None = None
) -> dict[str, tuple[float, float, float, float]]:
    """Estimated on-screen box of every label, as viser places it.

    Parameters
    ----------
    width, height : float
        Viewport size, CSS px, with the camera framed for it.
    texts : mapping of str to str, optional
        Text per label name (default: each label's ``sample``).

    Returns
    -------
    dict of str to (left, top, right, bottom)
        CSS px, origin top left, including viser's background padding.
    """
    out = {}
    names = list(LABELS)
    anchors, px_per_unit = project(np.array([LABELS[n].position for n in names]), width, height,
                                   with_scale=True)
    for name, (ax, ay), k in zip(names, anchors, px_per_unit, strict=True):
        spec = LABELS[name]
        text = spec.sample if texts is None or name not in texts else texts[name]
        w, h, pad = _block(text, spec.height * k)
        vertical, _, horizontal = spec.anchor.partition("-")
        # viser anchors the padded block (labelLayout.ts).
        if horizontal == "left":
            left = ax
        elif horizontal == "right":
            left = ax - w - pad
        else:
            left = ax - 0.5 * (w + pad)
        if vertical == "top":
            top = ay
        elif vertical == "bottom":
            top = ay - h - pad
        else:
            top = ay - 0.5 * (h + pad)
        out[name] = (left, top, left + w + pad, top + h + pad)
    return out


def boxes_overlap(a: tuple[float, ...], b: tuple[float, ...], margin: float = 0.0) -> bool:
    """Whether two (left, top, right, bottom) boxes overlap, or come closer than ``margin`` px."""
    return not (a[2] + margin <= b[0] or b[2] + margin <= a[0]
                or a[3] + margin <= b[1] or b[3] + margin <= a[1])
