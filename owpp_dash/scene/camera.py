"""Camera framing of the diagram: a fixed view that backs away for narrow viewports.

:func:`camera_pose` is pure; :func:`set_initial_camera` applies it to a viser
server's initial camera or to one client's camera, :func:`reset_view` to every
camera a target has. :func:`guard_widget_keys` keeps the arrow keys of a
focused slider (and other GUI widgets) from also turning the camera.
"""

from __future__ import annotations

import math
import threading
from typing import TYPE_CHECKING, Any

import numpy as np

from owpp_dash.page.page_script import run_script
from owpp_dash.scene.geometry import X_MAX, X_MIN

if TYPE_CHECKING:
    import viser

__all__ = [
    "CAMERA_FOV_DEG",
    "CAMERA_LOOK_AT",
    "CAMERA_POSITION",
    "CAMERA_REF_ASPECT",
    "WIDGET_KEY_GUARD_JS",
    "camera_pose",
    "guard_widget_keys",
    "reset_view",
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


def reset_view(target: viser.ViserServer | viser.ClientHandle) -> None:
    """Reframe the diagram: the pose of :func:`camera_pose` for each viewport, z up.

    Parameters
    ----------
    target : viser.ViserServer or viser.ClientHandle
        A client: its camera. A server: its initial camera and the camera of
        every connected client.
    """
    clients = [target] if getattr(target, "initial_camera", None) is None else [
        target, *target.get_clients().values()]  # type: ignore[union-attr]
    for c in clients:
        cam = getattr(c, "camera", None)
        if cam is not None and cam.update_timestamp:
            cam.up_direction = (0.0, 0.0, 1.0)
        set_initial_camera(c)


#: Client script for :func:`guard_widget_keys` (idempotent: installs one listener).
#:
#: viser 1.1.1's camera controls (``client/src/CameraControls.tsx``) listen for
#: keydown on ``document`` and turn or move the camera on the arrow keys and
#: W/A/S/D/Q/E, skipping only events from INPUT, TEXTAREA, SELECT and
#: contentEditable targets (``utils/isFormElement.ts``). A Mantine slider thumb
#: is a ``div role="slider"``, so its arrow keys moved the slider *and* the
#: camera, and there is no server option to turn keyboard camera control off.
#: This listener sits on ``<html>``, which a keydown passes after React's root
#: (the slider has handled it) and before ``document`` (the camera): for the
#: camera's keys from any element other than the page body or the canvas it
#: stops the propagation, so only the focused widget sees them.
WIDGET_KEY_GUARD_JS: str = """
if (!window.__owppWidgetKeyGuard) {
  window.__owppWidgetKeyGuard = true;
  const keys = new Set(["ArrowUp", "ArrowDown", "ArrowLeft", "ArrowRight",
                        "KeyW", "KeyA", "KeyS", "KeyD", "KeyQ", "KeyE"]);
  document.documentElement.addEventListener("keydown", (e) => {
    const t = e.target;
    if (!keys.has(e.code) || !(t instanceof Element)) return;
    if (t === document.body || t === document.documentElement) return;
    if (t.tagName === "CANVAS") return;
    e.stopPropagation();
  });
}
"""


def guard_widget_keys(target: viser.ViserServer | viser.ClientHandle) -> None:
    """Keep the keys of focused GUI widgets from moving the 3D camera (see
    :data:`WIDGET_KEY_GUARD_JS`); the canvas keeps its keyboard navigation.

    Sends the script with :func:`owpp_dash.page.page_script.run_script` on the
    target's GUI connection: a server's goes to every client, present and
    future; a client's to that browser.
    """
    run_script(target, WIDGET_KEY_GUARD_JS)
