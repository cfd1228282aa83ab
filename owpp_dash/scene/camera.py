"""Camera framing of the diagram: a fixed view that backs away for narrow viewports.

:func:`camera_pose` is pure; :func:`set_initial_camera` applies it to a viser
server's initial camera or to one client's camera.
"""

from __future__ import annotations

import math
import threading
from typing import TYPE_CHECKING, Any

import numpy as np

from owpp_dash.scene.geometry import X_MAX, X_MIN

if TYPE_CHECKING:
    import viser

__all__ = [
    "CAMERA_FOV_DEG",
    "CAMERA_LOOK_AT",
    "CAMERA_POSITION",
    "CAMERA_REF_ASPECT",
    "camera_pose",
    "set_initial_camera",
]


#: Camera that shows the whole diagram in a 16:9 viewport: position, look_at
#: and vertical field of view (deg).
CAMERA_POSITION: tuple[float, float, float] = (0.5 * (X_MIN + X_MAX), -11.8, 12.0)
CAMERA_LOOK_AT: tuple[float, float, float] = (0.5 * (X_MIN + X_MAX), -0.1, 0.8)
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
