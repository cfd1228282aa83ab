"""The 3D diagram as drawn in a real browser: legible, labels apart, keys, reset view.

viser draws scene labels in WebGL (signed-distance-field glyphs on a white
85 % quad, ``client/src/label/LabelRenderer.tsx``), not as DOM elements, so
there is no ``getBoundingClientRect()`` for them. This test measures what is
drawn instead: it hides every label, takes the picture, then shows one label
at a time and takes the box of the pixels that changed. Those boxes must be
pairwise apart and inside the canvas at each of 1600x1000, 1280x720,
1024x768 and the narrowest the dashboard draws it in (640 px), and a one-line
label must be at least a legible line tall. The labels
are screen-sized, as the dashboard draws them (``SystemScene(label_size="screen")``).

As the dashboard does, each browser gets its own ``SystemScene`` in
``client.scene``, its camera framed for its own viewport.

``OWPP_SCREENSHOT_DIR=/tmp/x`` also saves a picture per viewport there.
"""

from __future__ import annotations

import io
import itertools
import os
import time
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
import viser

from owpp_dash.scene import CAMERA_LOOK_AT, LABELS, LEGIBLE_EM_PX, SceneState, SystemScene, camera_pose
from owpp_dash.scene.diagram_layout import DIAGRAM_MIN_PX

pytestmark = pytest.mark.browser

VIEWPORTS = ((1600, 1000), (1280, 720), (1024, 768), (DIAGRAM_MIN_PX, 720))
"""The issue's three sizes, and the narrowest canvas the dashboard shows the diagram in."""
#: A state with wide numbers (negative flows, two-digit angle).
STATE = SceneState(delta=-1.05, Pe=-0.85, Qe=-0.35, Vt=1.02, Vm=0.98, VB=1.0, Pw=1.2, Qw=-0.4,
                   V1=1.01, Vdc=2.05, Phvdc=-1.15, Qhvdc=-0.25, Pline=-1.35)


def shot(page: Any) -> np.ndarray:
    """The whole viewport (it is all canvas) as (H, W, 3) int16."""
    from PIL import Image

    png = page.screenshot()
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(np.int16)


def diff_mask(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.abs(a - b).max(axis=-1) > 12


def wait_for(cond: Any, timeout: float = 30.0, what: str = "condition") -> Any:
    t0 = time.perf_counter()
    while True:
        out = cond()
        if out is not None and out is not False:
            return out
        assert time.perf_counter() - t0 < timeout, f"timed out waiting for {what}"
        time.sleep(0.05)


def settled(page: Any, differs_from: np.ndarray | None = None, timeout: float = 60.0) -> np.ndarray:
    """A screenshot equal to the previous one (and, if given, unlike ``differs_from``)."""
    prev = [shot(page)]

    def ok() -> np.ndarray | None:
        img = shot(page)
        same = not diff_mask(prev[0], img).any()
        prev[0] = img
        if same and (differs_from is None or diff_mask(differs_from, img).sum() > 10):
            return img
        return None

    return wait_for(ok, timeout, "a still picture")


@pytest.fixture
def per_client() -> Iterator[tuple[viser.ViserServer, dict[str, Any]]]:
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    made: dict[str, Any] = {}

    def on_connect(client: viser.ClientHandle) -> None:
        if made.get("minimize_panel", True):
            client.gui.main_panel.minimize()
        scene = SystemScene(client, idle_motion=False, label_size="screen")   # as the dashboard
        scene.show_state(STATE)
        made["controls"] = scene.add_playback_gui(client.gui)
        made["scene"], made["client"] = scene, client

    server.on_client_connect(on_connect)
    yield server, made
    if "scene" in made:
        made["scene"].close()
    server.stop()


def open_page(browser: Any, server: viser.ViserServer, made: dict[str, Any],
              width: int, height: int) -> Any:
    made.pop("scene", None)
    page = browser.new_page(viewport={"width": width, "height": height})
    # A fixed pixel ratio: viser's adaptive one re-renders everything slightly
    # differently whenever the (software) frame rate dips.
    page.goto(f"http://127.0.0.1:{server.get_port()}/?fixedDpr=1")
    page.wait_for_function("() => !document.body.innerText.includes('Connecting')",
                           timeout=60_000)
    wait_for(lambda: "scene" in made, 60.0, "the session's scene")
    cam = made["client"].camera
    pos, _ = camera_pose(width / height)
    wait_for(lambda: cam.update_timestamp and cam.image_width == width
             and np.allclose(cam.look_at, CAMERA_LOOK_AT, atol=1e-3)
             and np.allclose(cam.position, pos, atol=1e-2), 60.0, "the framed camera")
    close = page.locator(".mantine-Notification-closeButton")
    if close.count():
        close.first.click()
    return page


def drawn_label_boxes(page: Any, scene: SystemScene) -> dict[str, tuple[int, int, int, int]]:
    """(left, top, right, bottom) px of the changed pixels of each label, shown alone."""
    labels = {name: scene.nodes[name] for name in LABELS}
    for h in labels.values():
        h.visible = False
    assert scene.wait_idle()
    base = settled(page)
    boxes = {}
    for name, h in labels.items():
        h.visible = True
        if name in ("label_wind", "label_dc", "label_inverter", "label_pcc", "label_sg",
                    "label_inf"):
            assert h.text  # live labels carry their text
        img = settled(page, differs_from=base)
        ys, xs = np.nonzero(diff_mask(base, img))
        boxes[name] = (int(xs.min()), int(ys.min()), int(xs.max()) + 1, int(ys.max()) + 1)
        h.visible = False
        # the next label's picture starts from the base again (this one gone)
        wait_for(lambda: diff_mask(base, shot(page)).sum() <= 10, 60.0, "the label hidden again")
    for name, h in labels.items():  # as it was: the fault labels stay hidden
        h.visible = not name.startswith("fault_")
    return boxes


def apart(a: tuple[int, ...], b: tuple[int, ...]) -> bool:
    return a[2] <= b[0] or b[2] <= a[0] or a[3] <= b[1] or b[3] <= a[1]


@pytest.mark.parametrize("size", VIEWPORTS, ids=lambda wh: f"{wh[0]}x{wh[1]}")
def test_labels_are_apart_inside_the_canvas_and_legible(
    browser: Any, per_client: tuple[viser.ViserServer, dict[str, Any]], size: tuple[int, int]
) -> None:
    server, made = per_client
    width, height = size
    page = open_page(browser, server, made, width, height)
    try:
        canvas = page.locator("canvas").first.bounding_box()
        assert canvas is not None
        assert canvas["width"] == width and canvas["height"] == height
        boxes = drawn_label_boxes(page, made["scene"])
        if os.environ.get("OWPP_SCREENSHOT_DIR"):
            made["scene"].show_state(STATE)
            settled(page)
            page.screenshot(path=os.path.join(os.environ["OWPP_SCREENSHOT_DIR"],
                                              f"diagram_{width}x{height}.png"))
        overlaps = [(a, b) for a, b in itertools.combinations(boxes, 2)
                    if not apart(boxes[a], boxes[b])]
        assert not overlaps, {k: boxes[k] for pair in overlaps for k in pair}
        for name, (left, top, right, bottom) in boxes.items():
            # Not cut by an edge of the canvas (a clipped label would touch it).
            assert 0 < left and right < width and 0 < top and bottom < height, (name, boxes[name])
        # Legibility: a one-line label's drawn box is its line (1.17 em) plus
        # viser's padding (0.2 line). Rule: em >= LEGIBLE_EM_PX at 1280x720
        # and above; a smaller canvas shrinks the text in proportion.
        need = LEGIBLE_EM_PX * min(1.0, width / 1280)
        ems = {name: (boxes[name][3] - boxes[name][1]) / (1.17 * 1.2)
               for name in ("name_X1", "name_X2", "name_X3", "label_rectifier")}
        print(f"{width}x{height}: one-line label em (px) {ems}")
        assert min(ems.values()) >= need - 1.0, ems  # 1 px: anti-aliased edges
    finally:
        page.close()


def test_arrow_keys_on_a_focused_slider_leave_the_camera_still_and_reset_view_reframes(
    browser: Any, per_client: tuple[viser.ViserServer, dict[str, Any]]
) -> None:
    server, made = per_client
    made["minimize_panel"] = False
    page = open_page(browser, server, made, 1280, 720)
    try:
        scene, client, controls = made["scene"], made["client"], made["controls"]
        t = np.linspace(0.0, 2.0, 201)
        scene.load_run(t, {"delta": 0.5 + 0.1 * t, "P3": 1.3 + 0.1 * t})
        cam = client.camera
        wait_for(lambda: not controls.time_slider.disabled, 10.0, "the enabled scrubber")
        time.sleep(0.5)
        pos0 = np.array(cam.position)
        look0 = np.array(cam.look_at)
        stamp0 = cam.update_timestamp
        slider = page.get_by_role("slider").first
        slider.focus()
        for _ in range(5):
            slider.press("ArrowRight")
        # The keys reached the slider (five 0.01 s steps) ...
        wait_for(lambda: abs(scene.time - 0.05) < 0.006, 10.0, "the scrubber's five steps")
        time.sleep(1.0)  # a held camera key would have turned the view by now (50 deg/s)
        # ... and not the camera: the browser reported no move.
        assert np.allclose(cam.position, pos0, atol=1e-6), (cam.position, pos0)
        assert np.allclose(cam.look_at, look0, atol=1e-6)
        assert cam.update_timestamp == stamp0

        # Control: the same keys on the canvas do turn the camera ...
        page.mouse.click(640, 650)
        page.keyboard.down("ArrowRight")
        time.sleep(0.6)
        page.keyboard.up("ArrowRight")
        wait_for(lambda: not np.allclose(cam.position, pos0, atol=1e-3), 10.0,
                 "the camera turned by the canvas keys")
        # ... and "Reset view" frames the diagram again.
        page.get_by_role("button", name="Reset view").click()
        pos, look = camera_pose(1280 / 720)
        wait_for(lambda: np.allclose(cam.position, pos, atol=1e-2)
                 and np.allclose(cam.look_at, look, atol=1e-2), 20.0, "the reframed camera")
    finally:
        page.close()
