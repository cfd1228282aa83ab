"""Unit tests of the live 3D single-line diagram (owpp_dash.scene).

They run a real viser server on a free port (no browser) and observe the
scene through the server's handles and the messages it queues for clients.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable, Iterator

import numpy as np
import pytest
import viser

from owpp_dash import scene as sc
from owpp_dash.scene import Run, SceneState, SystemScene, geometry, voltage_color


def make_state(**kw: object) -> SceneState:
    base = dict(delta=0.6, Pe=0.5, Qe=0.1, Vt=1.0, Vm=1.0, VB=1.0, Pw=0.9, Qw=0.1, V1=1.0,
                Vdc=2.0, Phvdc=0.9, Qhvdc=0.05, Pline=1.4)
    base.update(kw)
    return SceneState(**base)  # type: ignore[arg-type]


#: An observation window (s) for checks that nothing happens: the scene has
#: first been waited idle (``wait_idle``), so this is not a synchronisation
#: sleep; a slow machine can only make such a check pass more easily.
QUIET_WINDOW = 0.3


def wait_until(cond: Callable[[], bool], timeout: float = 3.0) -> bool:
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < timeout:
        if cond():
            return True
        time.sleep(0.01)
    return cond()


def quat_angle_about(wxyz: np.ndarray, axis: tuple[float, float, float]) -> float:
    """Signed rotation angle of a quaternion about ``axis`` (assumed to be its axis)."""
    w = float(wxyz[0])
    v = np.asarray(wxyz[1:], dtype=float)
    s = float(np.dot(v, axis))
    return 2.0 * math.atan2(s, w)


class MessageCounter:
    """Counts the scene messages the server queues for its clients."""

    def __init__(self, server: viser.ViserServer) -> None:
        self.count = 0
        self.names: list[str] = []
        self._lock = threading.Lock()
        api = server.scene
        original = api._queue_scene_message

        def counting(message: object) -> None:
            with self._lock:
                self.count += 1
                self.names.append(str(getattr(message, "name", "")))
            original(message)  # type: ignore[arg-type]

        api._queue_scene_message = counting  # type: ignore[method-assign]

    def reset(self) -> None:
        with self._lock:
            self.count = 0
            self.names.clear()


@pytest.fixture
def server() -> Iterator[viser.ViserServer]:
    srv = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    yield srv
    srv.stop()


@pytest.fixture
def scene(server: viser.ViserServer) -> Iterator[SystemScene]:
    s = SystemScene(server, fps=30.0)
    yield s
    s.close()


# ---------------------------------------------------------------- colours
def test_voltage_color_is_monotone_and_saturates() -> None:
    v = np.linspace(0.5, 1.5, 401)
    rgb = np.array([voltage_color(x) for x in v], dtype=int)
    red_minus_blue = rgb[:, 0] - rgb[:, 2]
    assert np.all(np.diff(red_minus_blue) >= 0)
    # Strictly increasing inside the band, constant outside it.
    inside = (v > 0.9 + 1e-9) & (v < 1.1 - 1e-9)
    assert red_minus_blue[inside][-1] > red_minus_blue[inside][0]
    assert voltage_color(1.1) == voltage_color(1.3) == voltage_color(9.0) == sc.COLOR_HIGH
    assert voltage_color(0.9) == voltage_color(0.5) == voltage_color(0.0) == sc.COLOR_LOW
    assert voltage_color(1.0) == sc.COLOR_NOMINAL
    assert voltage_color(1.05) != voltage_color(1.0) != voltage_color(0.95)
    # Blue below nominal, red above.
    lo, hi = voltage_color(0.95), voltage_color(1.05)
    assert lo[2] > lo[0] and hi[0] > hi[2]
    assert all(0 <= c <= 255 for c in voltage_color(float("nan")))
    with pytest.raises(ValueError):
        voltage_color(1.0, span=0.0)


def test_scene_state_rejects_unknown_fault() -> None:
    with pytest.raises(ValueError):
        make_state(fault="generator")
    assert make_state(fault="pcc").fault == "pcc"


# ---------------------------------------------------------------- runs
def test_run_interpolates_numeric_fields_and_holds_fault() -> None:
    t = np.array([0.0, 1.0, 2.0, 3.0])
    y = {
        "delta": np.array([0.0, 1.0, 3.0, 3.0]),
        "Pe": np.array([0.5, 0.5, 0.1, 0.5]),
        "fault": [None, "infinite_bus", None, None],
        "omega": np.zeros(4),  # extra keys are ignored
    }
    base = make_state(Vm=0.97)
    run = Run(t, y, base=base)
    s = run.at(1.25)
    assert s.delta == pytest.approx(1.5)
    assert s.Pe == pytest.approx(0.4)
    assert s.Vm == pytest.approx(0.97)  # missing fields come from base
    assert s.fault == "infinite_bus"  # held from the sample at t = 1
    assert run.at(0.999).fault is None
    assert run.at(2.0).fault is None
    assert run.at(-5.0).delta == 0.0 and run.at(99.0).delta == 3.0  # clipped
    assert run.at(2.0).delta == pytest.approx(3.0)
    # A fault shorter than one frame is still found between two frames.
    assert run.fault_between(0.5, 2.5) == "infinite_bus"
    assert run.fault_between(2.1, 2.9) is None


def test_run_from_states_and_validation() -> None:
    states = [make_state(delta=d, fault=f) for d, f in ((0.1, None), (0.3, "pcc"))]
    run = Run([0.0, 0.5], states)
    assert run.at(0.25).delta == pytest.approx(0.2)
    assert run.at(0.5).fault == "pcc"
    with pytest.raises(ValueError):
        Run([0.0, 1.0], {"delta": [0.0, 1.0, 2.0]})
    with pytest.raises(ValueError):
        Run([1.0, 0.0], {"delta": [0.0, 1.0]})
    with pytest.raises(ValueError):
        Run([0.0, 1.0], {"fault": ["pcc", "bus 7"]})
    with pytest.raises(ValueError):
        Run([], {})
    codes = Run([0.0, 1.0, 2.0], {"fault": np.array([0, 2, 1])})
    assert [codes.at(x).fault for x in (0.0, 1.0, 2.0)] == [None, "infinite_bus", "pcc"]


# ---------------------------------------------------------------- the scene
def test_nodes_exist_under_diagram(server: viser.ViserServer, scene: SystemScene) -> None:
    names = set(server.scene._handle_from_node_name)
    for k in range(4):
        assert f"/diagram/hvdc/wind/t{k}/rotor" in names
        assert {f"/diagram/hvdc/wind/t{k}/rotor/blade{b}" for b in range(3)} <= names
    for n in ("/diagram/ac/sg/rotor/needle", "/diagram/ac/bus_pcc", "/diagram/ac/bus_inf",
              "/diagram/hvdc/dc_cable", "/diagram/hvdc/rectifier", "/diagram/hvdc/inverter",
              "/diagram/ac/bus_sg", "/diagram/hvdc/bus_v1", "/diagram/flow",
              "/diagram/fault_pcc", "/diagram/fault_infinite_bus", "/diagram/ac/label_pcc"):
        assert n in names, n
    flow = scene.nodes["flow"]
    assert flow.batched_positions.shape[0] >= 20
    labels = [h for n, h in server.scene._handle_from_node_name.items()
              if n.startswith("/diagram") and type(h).__name__ == "LabelHandle"]
    assert len(labels) >= 8


def test_show_state_draws_labels_colours_and_rotor(scene: SystemScene) -> None:
    s = make_state(delta=0.7, Vm=0.95, VB=1.0, Vt=1.04, Vdc=2.1, Pw=0.8)
    scene.show_state(s)
    n = scene.nodes
    assert wait_until(lambda: "Vm 0.950" in n["label_pcc"].text)
    assert n["bus_pcc"].color == voltage_color(0.95)
    assert n["bus_sg"].color == voltage_color(1.04)
    assert n["dc_cable"].color == voltage_color(2.1 / 2.0)
    assert "Vdc 2.100" in n["label_dc"].text
    assert "Pw 0.80" in n["label_wind"].text
    assert "40.1" in n["label_sg"].text  # 0.7 rad in degrees
    angle = quat_angle_about(n["sg_rotor"].wxyz, (0.0, -1.0, 0.0))
    assert angle == pytest.approx(0.7, abs=1e-6)
    assert n["hvdc"].visible
    scene.show_state(make_state(hvdc=False))
    assert wait_until(lambda: not n["hvdc"].visible)


def test_seek_maps_time_to_interpolated_sample(scene: SystemScene) -> None:
    t = np.linspace(0.0, 2.0, 21)  # 0.1 s samples
    delta = 0.5 + 0.3 * np.sin(2 * np.pi * t)
    scene.load_run(t, {"delta": delta, "Pe": t.copy()})
    tq = 0.537
    scene.seek(tq)
    i = 5  # t[5] = 0.5 <= tq < t[6] = 0.6
    w = (tq - t[i]) / (t[i + 1] - t[i])
    expected = delta[i] + w * (delta[i + 1] - delta[i])
    assert scene.time == pytest.approx(tq)
    assert scene.state.delta == pytest.approx(expected)
    assert scene.state.Pe == pytest.approx(tq)
    # The drawn needle follows on the next frame.
    rotor = scene.nodes["sg_rotor"]
    assert wait_until(
        lambda: abs(quat_angle_about(rotor.wxyz, (0.0, -1.0, 0.0)) - expected) < 1e-6)
    scene.seek(50.0)
    assert scene.time == pytest.approx(2.0)
    scene.seek(-1.0)
    assert scene.time == pytest.approx(0.0)


def test_seek_without_run_raises(scene: SystemScene) -> None:
    with pytest.raises(RuntimeError):
        scene.seek(1.0)


def test_playback_advances_and_stops_at_the_end(scene: SystemScene) -> None:
    t = np.linspace(0.0, 0.6, 61)
    scene.load_run(t, {"delta": t * 2.0})
    scene.set_speed(2.0)
    scene.play()
    assert scene.playing
    t0 = time.perf_counter()
    assert wait_until(lambda: not scene.playing, timeout=3.0)
    elapsed = time.perf_counter() - t0
    # 0.6 s of run at 2x takes about 0.3 s of wall time.
    assert 0.15 < elapsed < 3.0                # it follows the clock, not the frame count
    assert scene.time == pytest.approx(0.6)
    assert scene.state.delta == pytest.approx(1.2)
    scene.play()  # at the end: restarts from the beginning
    assert scene.time == pytest.approx(0.0) or scene.time < 0.6
    with pytest.raises(ValueError):
        scene.set_speed(8.0)


def test_paused_scene_sends_no_updates(server: viser.ViserServer) -> None:
    counter = MessageCounter(server)
    scene = SystemScene(server, fps=30.0)
    try:
        t = np.linspace(0.0, 10.0, 1001)
        scene.load_run(t, {"delta": 0.5 + 0.4 * np.sin(2 * np.pi * t), "Pw": np.full_like(t, 1)})
        scene.play()
        assert wait_until(lambda: scene.frames >= 2)
        counter.reset()
        f0 = scene.frames
        pos0 = scene.nodes["flow"].batched_positions.copy()
        # Each frame sends several scene messages and moves the markers.
        assert wait_until(lambda: scene.frames - f0 >= 5 and counter.count >= 5 * 4)
        assert not np.allclose(scene.nodes["flow"].batched_positions, pos0)
        assert not scene.wait_idle(0.1)  # playing: the thread never sleeps for good
        scene.pause()
        assert scene.wait_idle()  # the last, frozen frame is drawn
        counter.reset()
        f1 = scene.frames
        rotor_q = scene.nodes["sg_rotor"].wxyz.copy()
        time.sleep(2 * QUIET_WINDOW)
        assert counter.count == 0, counter.names[:10]
        assert scene.frames == f1
        assert np.allclose(scene.nodes["sg_rotor"].wxyz, rotor_q)
        assert scene.alive
    finally:
        scene.close()


def test_idle_scene_sleeps_and_coalesces_bursts(server: viser.ViserServer) -> None:
    scene = SystemScene(server, fps=30.0, idle_motion=False)
    try:
        scene.show_state(make_state())
        assert scene.wait_idle()
        f0 = scene.frames
        assert f0 >= 1
        time.sleep(QUIET_WINDOW)
        assert scene.frames == f0  # nothing moves: no frames
        t0 = time.perf_counter()
        for k in range(200):  # a slider drag, much faster than fps
            scene.show_state(make_state(Vm=0.9 + k * 0.001))
        call_time = time.perf_counter() - t0
        assert call_time < 2.0  # show_state returns at once (200 drawings would take ~7 s)
        assert wait_until(lambda: "Vm 1.099" in scene.nodes["label_pcc"].text)
        assert scene.wait_idle()
        assert scene.frames - f0 <= 10  # drawn at most ~fps times, latest wins
    finally:
        scene.close()


def test_idle_motion_turns_rotors_while_not_paused(scene: SystemScene) -> None:
    scene.show_state(make_state(Pw=1.0))
    a0 = scene.rotor_angle
    assert wait_until(lambda: abs(scene.rotor_angle - a0) > 0.05)
    scene.pause()
    assert scene.wait_idle()
    a1 = scene.rotor_angle
    time.sleep(QUIET_WINDOW)
    assert scene.rotor_angle == a1
    scene.play()  # no run loaded: resumes the idle motion
    assert wait_until(lambda: scene.rotor_angle != a1)


def make_motion() -> sc.Motion:
    paths = geometry.flow_path_points()
    lengths = [geometry.FlowPath(pts, geometry.FLOW_SPACING).length for _, pts in paths]
    return sc.Motion([name for name, _ in paths], lengths)


def test_motion_law_speed_proportional_to_power() -> None:
    motion = make_motion()
    motion.show(make_state(Pw=0.8, Phvdc=0.8, Pe=0.5, Pline=-0.6))
    names = motion.path_names
    ph0 = motion.phases.copy()
    motion.advance(0.1, time.perf_counter(), True)
    step = np.mod(motion.phases - ph0 + motion.lengths / 2, motion.lengths) - motion.lengths / 2
    k = sc.FLOW_UNITS_PER_S_PER_PU * 0.1
    assert step[names.index("dc")] == pytest.approx(k * 0.8)
    assert step[names.index("xt")] == pytest.approx(k * 0.5)
    assert step[names.index("x3")] == pytest.approx(-k * 0.6)  # reversed flow
    assert step[names.index("collector0")] == pytest.approx(k * 0.8 / 4)
    assert motion.rotor_angle == pytest.approx(sc.ROTOR_RAD_PER_S_PER_PU * 0.8 * 0.1)
    # Not moving: the step changes nothing.
    ph1, a1 = motion.phases.copy(), motion.rotor_angle
    motion.advance(0.1, time.perf_counter(), False)
    assert np.array_equal(motion.phases, ph1) and motion.rotor_angle == a1


def test_fault_flashes_at_the_faulted_bus(scene: SystemScene) -> None:
    scene.show_state(make_state(fault="pcc"))
    sph_pcc = scene.nodes["fault_pcc"]
    sph_inf = scene.nodes["fault_infinite_bus"]
    assert wait_until(lambda: sph_pcc.visible)
    assert not sph_inf.visible
    scales: set[float] = set()

    def pulsed() -> bool:
        scales.add(round(float(np.asarray(sph_pcc.scale).ravel()[0]), 3))
        return len(scales) >= 3

    assert wait_until(pulsed)  # it pulses
    scene.show_state(make_state(fault="infinite_bus"))
    assert wait_until(lambda: sph_inf.visible)
    scene.show_state(make_state(fault=None))
    # Held for FAULT_HOLD_S after the fault clears, then hidden.
    assert wait_until(lambda: not sph_inf.visible and not sph_pcc.visible,
                      timeout=sc.FAULT_HOLD_S + 1.0)


def test_close_stops_the_update_thread(server: viser.ViserServer) -> None:
    scene = SystemScene(server)
    scene.show_state(make_state())
    assert scene.alive
    scene.close()
    assert not scene.alive
    f = scene.frames
    scene.show_state(make_state(Vm=0.9))
    assert not scene.wait_idle(QUIET_WINDOW)  # no thread to draw it
    assert scene.frames == f
    scene.close()  # idempotent


def test_playback_gui_drives_the_scene(server: viser.ViserServer, scene: SystemScene) -> None:
    with server.gui.add_folder("Playback") as folder:
        pass
    controls = scene.add_playback_gui(folder)
    t = np.linspace(0.0, 4.0, 401)
    scene.load_run(t, {"delta": 0.1 * t})
    assert controls.time_slider.max == pytest.approx(4.0)
    assert not controls.time_slider.disabled
    controls.speed_dropdown.value = "0.5x"
    assert scene.speed == 0.5
    controls.play_button.value = True  # a click
    assert scene.playing
    assert wait_until(lambda: controls.play_button.label == "Pause")
    assert wait_until(lambda: controls.time_slider.value > 0.0)
    controls.play_button.value = True
    assert not scene.playing
    assert wait_until(lambda: controls.play_button.label == "Play")
    scene.seek(3.0)  # programmatic seeks move the scrubber
    assert wait_until(lambda: controls.time_slider.value == pytest.approx(3.0))


def test_initial_camera_points_at_the_diagram(server: viser.ViserServer) -> None:
    scene = SystemScene(server)
    try:
        cam = server.initial_camera
        assert np.allclose(cam.position, sc.CAMERA_POSITION)
        assert np.allclose(cam.look_at, sc.CAMERA_LOOK_AT)
        # The camera looks down on the diagram from the front (-y), and the
        # ground's corners are inside its view cone.
        pos, look = np.asarray(sc.CAMERA_POSITION), np.asarray(sc.CAMERA_LOOK_AT)
        axis = (look - pos) / np.linalg.norm(look - pos)
        assert axis[1] > 0 and axis[2] < 0
        half = 0.5 * cam.fov * 16 / 9  # generous horizontal half-angle at 16:9
        for corner in ((geometry.X_MIN, geometry.Y_MIN, 0), (geometry.X_MAX, geometry.Y_MAX, 0),
                       (geometry.X_MIN, geometry.Y_MAX, 0), (geometry.X_MAX, geometry.Y_MIN, 0)):
            d = np.asarray(corner, dtype=float) - pos
            angle = math.acos(float(np.dot(d, axis)) / np.linalg.norm(d))
            assert angle < half
    finally:
        scene.close()


def test_removed_nodes_stop_the_loop_instead_of_spinning(server: viser.ViserServer) -> None:
    scene = SystemScene(server)
    scene.show_state(make_state())
    assert wait_until(lambda: scene.frames >= 1)
    scene.nodes["root"].remove()  # removed behind the scene's back
    scene.show_state(make_state(Vm=0.9))
    assert wait_until(lambda: not scene.alive)
    scene.close()


def test_camera_backs_away_for_narrow_viewports() -> None:
    look = np.asarray(sc.CAMERA_LOOK_AT)
    wide_pos, wide_look = sc.camera_pose(16 / 9)
    assert np.allclose(wide_pos, sc.CAMERA_POSITION) and np.allclose(wide_look, look)
    assert np.allclose(sc.camera_pose(3.0)[0], sc.CAMERA_POSITION)  # wider: no change
    narrow_pos, _ = sc.camera_pose(0.5)
    d_wide = np.linalg.norm(wide_pos - look)
    d_narrow = np.linalg.norm(narrow_pos - look)
    assert d_narrow == pytest.approx(d_wide * (16 / 9) / 0.5)
    # Same viewing direction.
    assert np.allclose((narrow_pos - look) / d_narrow, (wide_pos - look) / d_wide)
    # The ground's x-extent fits the horizontal field of view at that aspect.
    fov = math.radians(sc.CAMERA_FOV_DEG)
    half_h = math.atan(math.tan(fov / 2) * 0.5)
    axis = (look - narrow_pos) / d_narrow
    for x in (geometry.X_MIN, geometry.X_MAX):
        d = np.array([x, geometry.Y_MIN, 0.0]) - narrow_pos
        horiz = abs(float(d[0]))
        depth = float(np.dot(d, axis))
        assert math.atan(horiz / depth) < half_h
    assert np.allclose(sc.camera_pose(float("nan"))[0], sc.CAMERA_POSITION)


# ---------------------------------------------------------------- pure parts
def rotate(wxyz: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate a vector by a unit quaternion (w, x, y, z)."""
    w, u = float(wxyz[0]), np.asarray(wxyz[1:], dtype=float)
    return v + 2.0 * np.cross(u, np.cross(u, v) + w * v)


def test_quaternions_rotate_as_documented() -> None:
    q = geometry.quat_axis_angle((0.0, 0.0, 2.0), math.pi / 2)  # axis need not be unit
    assert np.linalg.norm(q) == pytest.approx(1.0)
    assert np.allclose(rotate(q, np.array([1.0, 0.0, 0.0])), [0.0, 1.0, 0.0])
    rng = np.random.default_rng(3)
    dirs = [*rng.normal(size=(20, 3)), np.array([0.0, 0.0, 5.0]), np.array([0.0, 0.0, -1.0])]
    for d in dirs:
        q = geometry.quat_z_to(d)
        assert np.linalg.norm(q) == pytest.approx(1.0)
        assert np.allclose(rotate(q, np.array([0.0, 0.0, 1.0])), d / np.linalg.norm(d))


def test_torus_and_icosphere_meshes() -> None:
    v, f = geometry.torus_mesh(0.7, 0.08, 48, 12)
    assert v.shape == (48 * 12, 3) and f.shape == (4 * 48 * 12, 3)
    assert f.min() == 0 and f.max() == len(v) - 1
    ring = np.hypot(v[:, 0], v[:, 2])  # around the y axis
    assert np.allclose((ring - 0.7) ** 2 + v[:, 1] ** 2, 0.08**2, atol=1e-6)
    half = len(f) // 2
    assert np.array_equal(f[half:], f[:half, ::-1])  # both windings
    v, f = geometry.icosphere_mesh()
    assert v.shape == (42, 3) and f.shape == (80, 3)
    assert np.allclose(np.linalg.norm(v, axis=1), 1.0, atol=1e-6)
    edges = {tuple(sorted((int(a), int(b)))) for tri in f for a, b in ((tri[0], tri[1]),
                                                                      (tri[1], tri[2]),
                                                                      (tri[2], tri[0]))}
    assert len(v) - len(edges) + len(f) == 2  # a closed surface of genus 0


def test_flow_path_spaces_markers_evenly_on_the_polyline() -> None:
    p = geometry.FlowPath([(0.0, 0.0, 0.0), (3.0, 0.0, 0.0), (3.0, 2.0, 0.0)], spacing=0.55)
    assert p.length == pytest.approx(5.0)
    assert p.n == round(5.0 / 0.55) and p.spacing * p.n == pytest.approx(5.0)
    pos = p.positions(0.0)
    assert pos.shape == (p.n, 3) and np.allclose(pos[0], 0.0)
    on_line = (np.isclose(pos[:, 1], 0.0) & (pos[:, 0] <= 3.0)) | np.isclose(pos[:, 0], 3.0)
    assert on_line.all()
    assert np.allclose(p.positions(0.3 + p.length), p.positions(0.3))  # phase wraps
    assert geometry.FlowPath([(0, 0, 0), (0.1, 0, 0)], spacing=0.55).n == 2


def test_flow_paths_and_their_powers() -> None:
    paths = dict(geometry.flow_path_points())
    names = list(paths)
    assert names == ["collector0", "collector1", "collector2", "collector3",
                     "x1", "dc", "x2", "xt", "x3"]
    assert paths["x3"][0][0] == geometry.X_PCC and paths["x3"][-1][0] == geometry.X_INF
    assert paths["xt"][-1][0] == geometry.X_PCC  # the SG's power flows into the PCC
    s = make_state(Pw=0.8, Phvdc=0.7, Pe=0.5, Pline=-0.6)
    p = dict(zip(names, geometry.path_powers(s, names), strict=True))
    assert p["collector2"] == pytest.approx(0.2) and p["x1"] == pytest.approx(0.8)
    assert p["dc"] == p["x2"] == pytest.approx(0.7)
    assert p["xt"] == pytest.approx(0.5) and p["x3"] == pytest.approx(-0.6)
    sg_only = geometry.path_powers(make_state(hvdc=False), names)
    assert np.all(sg_only[:7] == 0.0) and sg_only[7] == pytest.approx(0.5)
    assert geometry.marker_size(0.01) == 0.0 == geometry.marker_size(-0.019)
    assert 0.06 < geometry.marker_size(0.5) < geometry.marker_size(-1.0) < geometry.marker_size(1.5)
    assert geometry.marker_size(1.5) == geometry.marker_size(9.0)
    assert geometry.grid_symbol_segments().shape == (15, 2, 3)


def test_label_texts_and_colours_name_existing_nodes(scene: SystemScene) -> None:
    s = make_state(delta=0.7, Vm=0.95, Vt=1.04, Vdc=2.1, V1=1.02, VB=0.0)
    texts, colors = sc.diagram.label_texts(s), sc.diagram.node_colors(s)
    assert set(texts) | set(colors) <= set(scene.nodes)
    assert texts["label_pcc"] == "PCC\nVm 0.950"
    assert "\u03b4 40.1\u00b0" in texts["label_sg"] and "VB 0.000" in texts["label_inf"]
    assert colors["bus_inf"] == sc.COLOR_LOW and colors["bus_v1"] == voltage_color(1.02)
    assert colors["dc_cable"] == voltage_color(1.05) and colors["sg_stator"] == colors["bus_sg"]


def test_motion_commands() -> None:
    m = make_motion()
    with pytest.raises(RuntimeError):
        m.seek(1.0)
    with pytest.raises(sc.SceneInputError):
        m.set_speed(0.1)
    m.load(Run([0.0, 1.0, 2.0], {"delta": [0.0, 1.0, 2.0]}))
    assert m.playhead == 0.0 and not m.playing
    m.play()
    m.advance(0.5, 0.0, True)
    assert m.playhead == pytest.approx(0.5) and m.state.delta == pytest.approx(0.5)
    m.set_speed(4.0)
    m.advance(1.0, 1.0, True)  # 4 s of run: stops at its end
    assert m.playhead == 2.0 and not m.playing
    m.play()  # at the end: from the start
    assert m.playing and m.playhead == 0.0
    m.pause()
    assert m.paused and not m.playing and not m.moving(0.0, idle_motion=True)
    m.seek(9.0)
    assert m.playhead == 2.0 and m.state.delta == 2.0
    m.show(make_state(delta=0.3))
    assert m.state.delta == 0.3 and m.run is not None  # the run stays loaded


def test_motion_holds_a_skipped_fault_and_pulses_only_when_moving() -> None:
    m = make_motion()
    t = np.linspace(0.0, 1.0, 101)
    fault = np.where((t > 0.5) & (t < 0.52), "pcc", None)  # shorter than one frame step
    m.load(Run(t, {"fault": fault}, base=make_state(Pw=0.0, Phvdc=0.0, Pe=0.0, Pline=0.0)))
    m.play()
    m.advance(0.45, 10.0, True)
    m.advance(0.1, 10.1, True)  # steps over the fault
    assert m.state.fault is None and m.frame(10.1, True).fault == "pcc"
    assert m.frame(10.1 + sc.FAULT_HOLD_S + 1e-3, True).fault is None
    m.pause()
    assert m.moving(10.2, idle_motion=True) is False
    m.paused = False
    assert m.moving(10.2, idle_motion=True)  # the held flash animates
    assert not m.moving(10.2, idle_motion=False)
    scales = set()
    for _ in range(10):
        m.advance(0.03, 10.2, True)
        scales.add(round(m.frame(10.2, True).flash_scale, 3))
    assert len(scales) >= 3 and all(0.55 <= x <= 1.0 for x in scales)
    assert m.frame(10.2, False).flash_scale == 1.0
    assert not sc.motion.is_moving(make_state(Pw=0.0, Phvdc=0.0, Pe=0.0, Pline=0.01))
    assert sc.motion.is_moving(make_state(Pw=0.0, Phvdc=0.0, Pe=0.0, Pline=0.0, fault="pcc"))
    assert not sc.motion.is_moving(make_state(Pw=1.0, Phvdc=1.0, Pe=0.0, Pline=0.0, hvdc=False))


def test_configure_slider_fits_the_run() -> None:
    class Slider:
        min = max = step = value = 0.0
        disabled = True

    c = sc.PlaybackControls(None, Slider(), None)
    sc.controls.configure_slider(c, Run([0.2, 0.4], {}))
    s = c.time_slider
    assert (s.min, s.max, s.step, s.value, s.disabled) == (0.2, 0.4, 0.001, 0.2, False)
    sc.controls.configure_slider(c, Run([1.0], {}))  # one sample: a non-empty range
    assert s.max == pytest.approx(1.001) and s.min == 1.0


def test_remove_takes_the_diagram_out_of_the_scene(server: viser.ViserServer) -> None:
    scene = SystemScene(server, root="/other/")
    assert scene.root == "/other" and "/other/flow" in server.scene._handle_from_node_name
    scene.remove()
    assert not scene.alive
    assert not any(n.startswith("/other") for n in server.scene._handle_from_node_name)
    with pytest.raises(ValueError):
        SystemScene(server, fps=0.0)


# ------------------------------------------------------- issue 12: legible diagram
def test_label_layout_does_not_overlap_and_fits_at_the_target_viewports() -> None:
    """The estimated on-screen boxes (camera framed per viewport, viser's
    constant-pixel labels) are pairwise apart and inside the canvas."""
    from itertools import combinations

    from owpp_dash.scene import labels as lb

    texts = {**sc.diagram.label_texts(make_state(delta=-1.2, Pe=-1.25, Qe=-0.45, Pline=-1.35,
                                                 Phvdc=-0.95, Qhvdc=-0.55, Pw=1.5, Qw=-0.6))}
    for w, h in ((1600, 1000), (1280, 720), (1024, 768)):
        for t in (None, texts):  # the samples, and long (negative) values
            boxes = lb.label_boxes(w, h, t)
            assert set(boxes) == set(lb.LABELS)
            for a, b in combinations(boxes, 2):
                assert not lb.boxes_overlap(boxes[a], boxes[b], margin=2.0), (w, h, a, b)
            for name, (left, top, right, bottom) in boxes.items():
                assert 0 <= left and right <= w and 0 <= top and bottom <= h, (w, h, name)


def test_label_boxes_follow_anchor_and_projection() -> None:
    """The estimate itself: the look-at point projects to the canvas centre, a
    bottom-anchored block sits above its anchor, a right-anchored one left of it."""
    from owpp_dash.scene import labels as lb

    centre = lb.project(np.array([sc.CAMERA_LOOK_AT]), 1280, 720)[0]
    assert centre == pytest.approx((640.0, 360.0), abs=1e-6)
    far_left = lb.project(np.array([[geometry.X_MIN, 0.0, 0.0], [geometry.X_MAX, 0.0, 0.0]]),
                          1024, 768)
    assert 0 < far_left[0, 0] < far_left[1, 0] < 1024
    boxes = lb.label_boxes(1280, 720)
    for name, spec in lb.LABELS.items():
        ax, ay = lb.project(np.array([spec.position]), 1280, 720)[0]
        left, top, right, bottom = boxes[name]
        if spec.anchor.startswith("bottom"):
            assert bottom == pytest.approx(ay)
        if spec.anchor.endswith("right"):
            assert right == pytest.approx(ax)
        n_lines = spec.sample.count("\n") + 1
        k = lb.project(np.array([spec.position]), 1280, 720, with_scale=True)[1][0]
        assert bottom - top == pytest.approx(1.2 * 1.17 * spec.height * k * n_lines, rel=0.2)
    # Sized in the scene: halving the canvas halves every box (to perspective).
    small = lb.label_boxes(640, 360)
    for name in boxes:
        big_w = boxes[name][2] - boxes[name][0]
        assert small[name][2] - small[name][0] == pytest.approx(0.5 * big_w, rel=0.02)


def test_every_label_is_at_least_the_legible_size(scene: SystemScene) -> None:
    """Rule: em >= 13 CSS px for every label in a 1280 x 720 canvas, framed."""
    from owpp_dash.scene import labels as lb

    names = list(lb.LABELS)
    _, k = lb.project(np.array([lb.LABELS[n].position for n in names]), 1280, 720,
                      with_scale=True)
    for name, px_per_unit in zip(names, k, strict=True):
        spec = lb.LABELS[name]
        assert spec.height * px_per_unit >= sc.LEGIBLE_EM_PX >= 13.0, name
        if name in scene.nodes:
            assert scene.nodes[name].font_size_mode == "scene"
            assert scene.nodes[name].font_scene_height == pytest.approx(spec.height)


def test_run_draws_the_line_power_series_and_says_when_it_is_missing(
    scene: SystemScene,
) -> None:
    t = np.linspace(0.0, 1.0, 11)
    pline = 1.3 + 0.2 * t
    for key in ("Pline", "P_line", "P3"):
        run = Run(t, {"delta": 0.1 * t, "P3" if key == "P3" else key: pline},
                  base=make_state(Pline=9.0))
        assert run.at(0.5).Pline == pytest.approx(1.4)
    scene.load_run(t, {"delta": 0.1 * t, "P3": pline})
    scene.seek(1.0)
    assert wait_until(lambda: "P 1.50" in scene.nodes["label_inf"].text)
    scene.seek(0.0)
    assert wait_until(lambda: "P 1.30" in scene.nodes["label_inf"].text)
    # No line-power series: the label says so, it does not freeze the
    # operating point's value; no flow markers move on X3.
    scene.show_state(make_state(Pline=1.3))
    run = scene.load_run(t, {"delta": 0.1 * t, "Pe": 0.5 + t})
    assert math.isnan(run.at(0.5).Pline) and math.isnan(run.at(0.5).Qe)
    assert wait_until(lambda: "P \u2014" in scene.nodes["label_inf"].text)
    assert "Qe \u2014" in scene.nodes["label_sg"].text
    assert "1.30" not in scene.nodes["label_inf"].text
    names = list(scene.path_names)
    powers = geometry.path_powers(run.at(0.5), names)
    assert powers[names.index("x3")] == 0.0 and np.all(np.isfinite(powers))
    assert sc.voltage_color(float("nan")) == sc.COLOR_NOMINAL


class FakeCamera:
    """The parts of a viser client camera that reset_view touches."""

    def __init__(self, width: int, height: int) -> None:
        self.update_timestamp = 1.0
        self.image_width, self.image_height = width, height
        self.position = np.array([50.0, 3.0, -2.0])
        self.look_at = np.array([9.0, 9.0, 9.0])
        self.up_direction = np.array([1.0, 0.0, 0.0])
        self.fov = 1.0


class FakeClient:
    def __init__(self, width: int, height: int) -> None:
        self.camera = FakeCamera(width, height)


def test_reset_view_reframes_the_client_camera_for_its_viewport() -> None:
    client = FakeClient(1024, 768)
    sc.reset_view(client)  # type: ignore[arg-type]
    pos, look = sc.camera_pose(1024 / 768)
    cam = client.camera
    assert np.allclose(cam.position, pos) and np.allclose(cam.look_at, look)
    assert np.allclose(cam.up_direction, (0.0, 0.0, 1.0))
    assert cam.fov == pytest.approx(math.radians(sc.CAMERA_FOV_DEG))
    # Narrower than 16:9: the camera backs away from the diagram.
    assert np.linalg.norm(pos - look) > np.linalg.norm(sc.camera_pose(16 / 9)[0] - look) * 1.2


def test_reset_view_button_reframes_the_clicking_client(scene: SystemScene) -> None:
    controls = scene.add_playback_gui(scene.server.gui)
    button = controls.reset_view_button
    assert button is not None and button.label == "Reset view"
    client = FakeClient(1600, 1000)
    calls = []
    scene.reset_view = lambda c=None: calls.append(c)  # type: ignore[method-assign]
    for cb in button._impl.update_cb:
        cb(viser.GuiEvent(client=client, client_id=0, target=button))  # type: ignore[arg-type]
    assert calls == [client]


def test_widget_key_guard_is_sent_to_the_browser(server: viser.ViserServer) -> None:
    """The guard script goes out on the GUI connection (unless switched off)."""
    sent: list[str] = []
    ws = server.gui._websock_interface  # type: ignore[attr-defined]
    original = ws.queue_message

    def record(message: object) -> None:
        sent.append(getattr(message, "source", ""))
        original(message)

    ws.queue_message = record
    try:
        with SystemScene(server, guard_keys=False):
            pass
        assert not any("__owppWidgetKeyGuard" in s for s in sent)
        with SystemScene(server, root="/d2"):
            pass
        assert sum("__owppWidgetKeyGuard" in s for s in sent) == 1
    finally:
        ws.queue_message = original
    js = sc.camera.WIDGET_KEY_GUARD_JS
    assert "stopPropagation" in js and "ArrowRight" in js and "documentElement" in js


def test_the_infinite_bus_label_is_clear_of_the_generator_dial() -> None:
    """Its box keeps >= 80 px (1280x720) from the dial's projected extent (the
    old label, above the grid symbol, was 45 px from it, beside it)."""
    from owpp_dash.scene import labels as lb

    x, y = geometry.SG
    r = 0.78  # the stator ring's outer radius, scene units
    ring = np.array([(x - r, y, 0.95), (x + r, y, 0.95), (x, y, 0.95 + r), (x, y, 0.95 - r)])
    for w, h in ((1280, 720), (1024, 768)):
        p = lb.project(ring, w, h)
        dial = (p[:, 0].min(), p[:, 1].min(), p[:, 0].max(), p[:, 1].max())
        box = lb.label_boxes(w, h)["label_inf"]
        dx = max(dial[0] - box[2], box[0] - dial[2], 0.0)
        dy = max(dial[1] - box[3], box[1] - dial[3], 0.0)
        assert math.hypot(dx, dy) >= 80.0 * w / 1280, (w, h, dx, dy)


def test_the_diagram_can_be_hidden_and_shown(scene: SystemScene) -> None:
    assert scene.visible
    assert scene.hint is None
    scene.visible = False
    assert not scene.nodes["root"].visible and not scene.visible
    assert scene.hint.visible                          # the empty view says why, and what to do
    hint = scene.hint.text
    assert "Large 3D" in hint and max(len(line) for line in hint.splitlines()) <= 18
    scene.visible = True
    assert scene.nodes["root"].visible and not scene.hint.visible


def test_a_hidden_diagram_sends_nothing_and_shows_the_latest_state_again(
        server: viser.ViserServer) -> None:
    """While hidden no node is updated (each scene message makes the browser draw WebGL
    frames, costly in software); shown again, it draws the latest state."""
    scene = SystemScene(server, idle_motion=False)
    try:
        scene.show_state(make_state(Vm=0.95))
        assert scene.wait_idle()
        pcc = scene.nodes["label_pcc"]
        assert "Vm 0.950" in pcc.text
        scene.visible = False
        for k in range(20):
            scene.show_state(make_state(Vm=1.0 + k * 0.001))
        assert scene.wait_idle()
        assert "Vm 0.950" in pcc.text                 # not sent
        scene.visible = True
        assert wait_until(lambda: "Vm 1.019" in pcc.text)
    finally:
        scene.close()


def test_label_size_mode_is_scene_or_screen() -> None:
    import viser

    from owpp_dash.scene.diagram import SCREEN_LABEL_SCALE, Diagram

    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        d = Diagram(server.scene, "/s", "screen")
        lab = d.nodes["label_sg"]
        assert lab.font_size_mode == "screen" and lab.font_screen_scale == SCREEN_LABEL_SCALE
        d2 = Diagram(server.scene, "/t")
        assert d2.nodes["label_sg"].font_size_mode == "scene"
        with pytest.raises(ValueError, match="label_size"):
            Diagram(server.scene, "/u", "huge")
    finally:
        server.stop()
