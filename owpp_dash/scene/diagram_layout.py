"""Where the 3D diagram goes in a session's page: framed for its viewport, hidden where narrow.

A mixin of :class:`owpp_dash.session.session.Session` (it provides ``client``, ``scene``,
``views``, ``_closed``, ``_framed`` and ``_diagram_shown``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from owpp_dash import scene as sc

__all__ = ["DIAGRAM_MIN_PX", "DiagramLayout"]

DIAGRAM_MIN_PX = 800
"""Narrowest 3D viewport (CSS px) in which the diagram is drawn: below it (the gap
between the panels is ~150 px at 1280×720, ~480 px at 1600×1000) its labels cannot
all stay apart, so the diagram is hidden until *Large 3D diagram* (or a wider window) gives it room."""


class DiagramLayout:
    """Camera framing, hiding in a narrow gap, and *Large 3D diagram*."""

    client: Any
    scene: Any
    views: Any
    _closed: bool
    _framed: tuple[float, np.ndarray] | None
    _diagram_shown: bool

    def _on_camera(self, cam: Any) -> None:
        """Re-frame the diagram when the 3D viewport's shape changes (the
        panels dock after the first camera report), until the user moves the
        camera themselves."""
        if self._closed or cam.image_height <= 0 or cam.image_width <= 0:
            return
        self._fit_diagram(cam.image_width)
        aspect = cam.image_width / cam.image_height
        if self._framed is not None:
            framed_aspect, framed_pos = self._framed
            if np.linalg.norm(np.asarray(cam.position) - framed_pos) > 1e-3:
                return          # the user navigated: leave their view alone
            if abs(aspect / framed_aspect - 1.0) < 0.03:     # False for a NaN aspect
                return
        pos, _look = sc.camera_pose(aspect)
        self._framed = (aspect, pos)
        sc.set_initial_camera(self.client)

    def _fit_diagram(self, width_px: int) -> None:
        """Hide the diagram in a gap narrower than :data:`DIAGRAM_MIN_PX` (where its
        labels could only pile up), show it again once the gap is wide enough
        (e.g. with *Large 3D diagram*)."""
        wide = width_px >= DIAGRAM_MIN_PX
        if wide != self._diagram_shown:       # hidden from the start: never built until shown
            self.scene.visible = wide
            self._diagram_shown = wide

    def show_large_diagram(self, large: bool) -> None:
        """Fold the results panel away (``large``) so the 3D diagram takes the centre,
        or bring it back. The camera re-frames to the new viewport shape."""
        if large:
            self.views.panel.minimize()
        else:
            self.views.panel.expand()
        if self._framed is not None:     # re-frame on the resized viewport's report
            self._framed = (math.nan, self._framed[1])
