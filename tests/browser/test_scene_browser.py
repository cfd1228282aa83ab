"""The 3D single-line diagram in a real browser (headless Debian chromium).

Runs ``examples/scene_demo.py``'s scene in-process on a free port, opens it,
and checks that the diagram is drawn, that it moves while playing (pixels of
consecutive screenshots differ, node positions change on the server) and that
it stands still when paused (identical screenshots, no scene messages).

``OWPP_SAVE_SCREENSHOTS=1`` also writes the README screenshot to
``assets/scene.png``.
"""

from __future__ import annotations

import importlib.util
import io
import os
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import viser

from owpp_dash.scene import SystemScene

pytestmark = pytest.mark.browser

ROOT = Path(__file__).resolve().parents[2]
VIEWPORT = {"width": 1280, "height": 720}
#: Observation window (s) for "nothing changes" checks, taken only after the
#: scene was waited idle and the page still: a slow machine cannot fail them.
QUIET_WINDOW = 0.6


def load_demo() -> Any:
    """Import examples/scene_demo.py as a module."""
    spec = importlib.util.spec_from_file_location("scene_demo", ROOT / "examples" / "scene_demo.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def screenshot(page: Any) -> np.ndarray:
    """The diagram's band of the viewport as an (H, W, 3) uint8 array.

    The band leaves out the notification at the top left and the control
    panel at the top right, which are not part of the scene.
    """
    from PIL import Image

    png = page.screenshot(clip={"x": 0, "y": 170, "width": VIEWPORT["width"], "height": 400})
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))


def changed_pixels(a: np.ndarray, b: np.ndarray) -> int:
    """Number of pixels whose colour differs by more than a little."""
    return int(np.count_nonzero(np.abs(a.astype(int) - b.astype(int)).max(axis=-1) > 8))


class SceneCounter:
    """Counts scene messages the server queues for its clients."""

    def __init__(self, server: viser.ViserServer) -> None:
        self.count = 0
        self._lock = threading.Lock()
        original = server.scene._queue_scene_message

        def counting(message: object) -> None:
            with self._lock:
                self.count += 1
            original(message)  # type: ignore[arg-type]

        server.scene._queue_scene_message = counting  # type: ignore[method-assign]


def looks_drawn(img: np.ndarray) -> bool:
    """Whether the band shows the diagram: sea, flow markers, dark converter stations."""
    px = img.reshape(-1, 3).astype(int)
    non_white = np.count_nonzero(px.min(axis=1) < 235)
    sea = np.count_nonzero((px[:, 2] - px[:, 0] > 25) & (px[:, 2] > 200))
    markers = np.count_nonzero((px[:, 0] > 180) & (px[:, 1] > 120) & (px[:, 2] < 110))
    dark = np.count_nonzero(px.max(axis=1) < 90)
    return bool(non_white > 0.15 * px.shape[0] and sea > 5000 and markers > 30 and dark > 1000)


def wait_image(page: Any, pred: Any, timeout: float = 60.0) -> np.ndarray:
    """Take screenshots until ``pred(image)`` holds; return that image."""
    t0 = time.perf_counter()
    img = screenshot(page)
    while not pred(img):
        assert time.perf_counter() - t0 < timeout, "the page never showed what was waited for"
        img = screenshot(page)
    return img


def wait_moving(page: Any, min_pixels: int = 200, timeout: float = 30.0) -> int:
    """Wait until the picture changes by more than ``min_pixels``; return the count."""
    first = screenshot(page)
    img = wait_image(page, lambda b: changed_pixels(first, b) > min_pixels, timeout)
    return changed_pixels(first, img)


def wait_still(page: Any, timeout: float = 30.0) -> np.ndarray:
    """Wait until two consecutive screenshots are identical; return the second."""
    prev = [screenshot(page)]

    def same(img: np.ndarray) -> bool:
        ok = changed_pixels(prev[0], img) == 0
        prev[0] = img
        return ok

    return wait_image(page, same, timeout)


def open_scene_page(browser: Any, server: viser.ViserServer) -> Any:
    """A page on ``server``, once it is connected and has a canvas."""
    page = browser.new_page(viewport=VIEWPORT)
    page.goto(f"http://127.0.0.1:{server.get_port()}")
    page.wait_for_function("() => !document.body.innerText.includes('Connecting')",
                           timeout=30_000)
    page.wait_for_selector("canvas", timeout=10_000)
    return page


@pytest.fixture
def demo() -> Iterator[tuple[Any, Any, SceneCounter]]:
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    counter = SceneCounter(server)
    scene = load_demo().build(server, autoplay=False)
    yield server, scene, counter
    scene.close()
    server.stop()


def test_diagram_is_drawn_moves_when_playing_and_stops_when_paused(
    browser: Any, demo: tuple[Any, Any, SceneCounter]
) -> None:
    server, scene, counter = demo
    page = open_scene_page(browser, server)
    try:
        assert _wait(lambda: len(server.get_clients()) == 1, timeout=30.0)
        # Drawn (the first render of ~350 nodes takes a while in software WebGL).
        wait_image(page, looks_drawn)
        names = set(server.scene._handle_from_node_name)
        assert {"/diagram/ac/sg/rotor", "/diagram/flow", "/diagram/hvdc/wind/t0/rotor"} <= names

        # Play (from the page): frames differ, nodes move. At 0.25x the 12 s
        # run lasts 48 s, so it is still playing when Pause is clicked even on
        # a loaded machine (a click after its end would restart it).
        scene.set_speed(0.25)
        page.get_by_role("button", name="Play").click()
        assert _wait(lambda: scene.playing)
        pos0 = scene.nodes["flow"].batched_positions.copy()
        rot0 = scene.nodes["sg_rotor"].wxyz.copy()
        assert wait_moving(page) > 200
        assert _wait(lambda: not np.allclose(scene.nodes["flow"].batched_positions, pos0))
        assert _wait(lambda: not np.allclose(scene.nodes["sg_rotor"].wxyz, rot0))
        assert _wait(lambda: scene.time > 0.2)
        assert scene.playing

        # Pause (from the page): the picture and the server stand still.
        page.get_by_role("button", name="Pause").click()
        assert _wait(lambda: not scene.playing)
        _assert_stands_still(page, scene, counter)

        if os.environ.get("OWPP_SAVE_SCREENSHOTS"):
            _save_readme_screenshot(page, scene)

        # The scrubber seeks: one arrow key moves the playhead by one step.
        t_paused = scene.time
        slider = page.get_by_role("slider").first
        slider.focus()
        slider.press("ArrowRight")
        assert _wait(lambda: abs(scene.time - (t_paused + 0.01)) < 0.006), scene.time
        assert float(slider.get_attribute("aria-valuenow")) == pytest.approx(scene.time, abs=1e-6)
    finally:
        page.close()


def _assert_stands_still(page: Any, scene: SystemScene, counter: SceneCounter) -> None:
    """The paused scene sends nothing and the page's picture does not change."""
    assert scene.wait_idle()  # the frozen frame is sent and the update thread sleeps
    c = wait_still(page)  # ... and the browser has drawn it
    t_paused = scene.time
    n0 = counter.count
    time.sleep(QUIET_WINDOW)
    assert changed_pixels(c, screenshot(page)) == 0
    assert counter.count == n0
    assert scene.time == t_paused


def _wait(cond: Any, timeout: float = 20.0) -> bool:
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < timeout:
        if cond():
            return True
        time.sleep(0.02)
    return bool(cond())


def _save_readme_screenshot(page: Any, scene: Any) -> None:
    """assets/scene.png: the diagram during the fault's swing."""
    close = page.locator(".mantine-Notification-closeButton")
    if close.count():
        close.first.click()
    scene.server.gui.main_panel.minimize()  # it would hide the generator's label
    scene.seek(1.05)  # inside the 7-cycle fault of the demo run
    assert scene.wait_idle()
    wait_still(page)
    (ROOT / "assets").mkdir(exist_ok=True)
    page.screenshot(path=str(ROOT / "assets" / "scene.png"),
                    clip={"x": 0, "y": 0, "width": VIEWPORT["width"], "height": 560})
    scene.server.gui.main_panel.expand()
    page.get_by_role("slider").first.wait_for(timeout=30_000)
