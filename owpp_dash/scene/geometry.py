"""Layout and mesh geometry of the single-line diagram (pure, no viser).

The diagram lies on the x-y plane with z up; the camera looks from -y. This
module holds where every element sits (scene units), the meshes the diagram
draws (a torus, an icosphere), quaternion helpers, the polylines along which
flow markers travel and which power each of them carries.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from owpp_dash.scene.state import SceneState

__all__ = [
    "BLADE_L",
    "COAST_X",
    "FLOW_MIN_POWER",
    "FLOW_SPACING",
    "INV",
    "RECT",
    "SG",
    "TOWER_H",
    "TURBINES",
    "XT",
    "X_INF",
    "X_MAX",
    "X_MIN",
    "X_PCC",
    "X_SGBUS",
    "X_V1",
    "Y_HVDC",
    "Y_LINE",
    "Y_MAX",
    "Y_MIN",
    "Y_SG",
    "Z_LINE",
    "FlowPath",
    "flow_path_points",
    "grid_symbol_segments",
    "icosphere_mesh",
    "marker_size",
    "path_powers",
    "quat_axis_angle",
    "quat_z_to",
    "torus_mesh",
]

#: Height of lines and buses above the ground.
Z_LINE = 0.12
#: (x, y) of the wind turbines.
TURBINES: tuple[tuple[float, float], ...] = ((-9.7, 1.3), (-8.2, 1.3), (-9.7, -0.9), (-8.2, -0.9))
TOWER_H = 1.7
BLADE_L = 0.68
X_V1 = -6.8
RECT = (-5.4, 0.2)
INV = (-0.7, 0.2)
X_PCC = 1.2
Y_HVDC = 0.2
Y_SG = 1.6
Y_LINE = -1.2
XT = (2.7, Y_SG)
X_SGBUS = 4.0
SG = (5.4, Y_SG)
X_INF = 6.3
COAST_X = -3.0
#: Ground extent (x and y).
X_MIN, X_MAX = -10.9, 7.7
Y_MIN, Y_MAX = -2.5, 2.8

#: Spacing of the flow markers along a path, scene units.
FLOW_SPACING: float = 0.55
#: Flow markers are hidden below this |P| (pu).
FLOW_MIN_POWER: float = 0.02


def quat_axis_angle(axis: Sequence[float], angle: float) -> np.ndarray:
    """Unit quaternion (w, x, y, z), shape (4,), for ``angle`` rad about ``axis``."""
    a = np.asarray(axis, dtype=float)
    a = a / np.linalg.norm(a)
    h = 0.5 * angle
    return np.concatenate(([math.cos(h)], math.sin(h) * a))


def quat_z_to(direction: Sequence[float] | np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z), shape (4,), rotating +z onto ``direction``."""
    d = np.asarray(direction, dtype=float)
    d = d / np.linalg.norm(d)
    z = np.array([0.0, 0.0, 1.0])
    c = float(np.dot(z, d))
    if c > 1.0 - 1e-9:
        return np.array([1.0, 0.0, 0.0, 0.0])
    if c < -1.0 + 1e-9:
        return np.array([0.0, 1.0, 0.0, 0.0])
    return quat_axis_angle(np.cross(z, d), math.acos(c))


def torus_mesh(
    major: float, minor: float, n_major: int = 40, n_minor: int = 12
) -> tuple[np.ndarray, np.ndarray]:
    """A torus around the y axis, with faces of both windings.

    Parameters
    ----------
    major, minor : float
        Radius of the ring's centre line and of its tube, scene units.
    n_major, n_minor : int, optional
        Segments around the ring and around the tube.

    Returns
    -------
    vertices : numpy.ndarray, shape (n_major * n_minor, 3), float32
    faces : numpy.ndarray, shape (4 * n_major * n_minor, 3), uint32
        Every triangle twice (both windings), so the ring is lit from either side.
    """
    u = np.linspace(0.0, 2.0 * np.pi, n_major, endpoint=False)
    v = np.linspace(0.0, 2.0 * np.pi, n_minor, endpoint=False)
    uu, vv = np.meshgrid(u, v, indexing="ij")
    rr = major + minor * np.cos(vv)
    verts = np.stack([rr * np.cos(uu), minor * np.sin(vv), rr * np.sin(uu)], axis=-1)
    verts = verts.reshape(-1, 3).astype(np.float32)
    i = np.arange(n_major)[:, None]
    j = np.arange(n_minor)[None, :]
    a = i * n_minor + j
    b = ((i + 1) % n_major) * n_minor + j
    c = ((i + 1) % n_major) * n_minor + (j + 1) % n_minor
    d = i * n_minor + (j + 1) % n_minor
    faces = np.concatenate(
        [np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)]
    )
    faces = np.concatenate([faces, faces[:, ::-1]]).astype(np.uint32)
    return verts, faces


_ICO_P = (1.0 + math.sqrt(5.0)) / 2.0
_ICO_VERTS = (
    (-1, _ICO_P, 0), (1, _ICO_P, 0), (-1, -_ICO_P, 0), (1, -_ICO_P, 0),
    (0, -1, _ICO_P), (0, 1, _ICO_P), (0, -1, -_ICO_P), (0, 1, -_ICO_P),
    (_ICO_P, 0, -1), (_ICO_P, 0, 1), (-_ICO_P, 0, -1), (-_ICO_P, 0, 1),
)
_ICO_FACES = (
    (0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11),
    (1, 5, 9), (5, 11, 4), (11, 10, 2), (10, 7, 6), (7, 1, 8),
    (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8), (3, 8, 9),
    (4, 9, 5), (2, 4, 11), (6, 2, 10), (8, 6, 7), (9, 8, 1),
)


def icosphere_mesh() -> tuple[np.ndarray, np.ndarray]:
    """A unit icosahedron subdivided once.

    Returns
    -------
    vertices : numpy.ndarray, shape (42, 3), float32
        On the unit sphere.
    faces : numpy.ndarray, shape (80, 3), uint32
    """
    vl = [np.array(v, dtype=float) / np.linalg.norm(v) for v in _ICO_VERTS]
    cache: dict[tuple[int, int], int] = {}

    def mid(a: int, b: int) -> int:
        key = (min(a, b), max(a, b))
        if key not in cache:
            m = vl[a] + vl[b]
            vl.append(m / np.linalg.norm(m))
            cache[key] = len(vl) - 1
        return cache[key]

    out = []
    for a, b, c in _ICO_FACES:
        ab, bc, ca = mid(a, b), mid(b, c), mid(c, a)
        out += [(a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca)]
    return np.array(vl, dtype=np.float32), np.array(out, dtype=np.uint32)


class FlowPath:
    """A polyline along which evenly spaced flow markers travel.

    Parameters
    ----------
    points : sequence of (x, y, z), length >= 2
        Vertices of the polyline, scene units.
    spacing : float
        Wanted distance between markers; rounded so that a whole number
        (at least 2) fits the path's length.
    """

    def __init__(self, points: Sequence[Sequence[float]], spacing: float) -> None:
        pts = np.asarray(points, dtype=float)
        seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        self.points = pts
        self.s = np.concatenate(([0.0], np.cumsum(seg)))
        self.length = float(self.s[-1])
        self.n = max(2, int(round(self.length / spacing)))
        self.spacing = self.length / self.n
        self.offsets = np.arange(self.n) * self.spacing

    def positions(self, phase: float) -> np.ndarray:
        """Positions, shape (n, 3), of the markers when the first is at arc length ``phase``."""
        s = np.mod(phase + self.offsets, self.length)
        return np.stack([np.interp(s, self.s, self.points[:, k]) for k in range(3)], axis=-1)


def flow_path_points() -> list[tuple[str, list[tuple[float, float, float]]]]:
    """The flow paths, each as (name, polyline), in the drawn power direction.

    ``collector0..3`` run from each turbine to the V1 bus, ``x1`` from V1 to
    the rectifier, ``dc`` along the cable, ``x2`` from the inverter to the
    PCC, ``xt`` from the generator through the transformer to the PCC and
    ``x3`` from the PCC to the infinite bus.
    """
    z = Z_LINE
    paths: list[tuple[str, list[tuple[float, float, float]]]] = [
        (f"collector{k}", [(x, y, z), (X_V1, y, z)]) for k, (x, y) in enumerate(TURBINES)
    ]
    paths += [
        ("x1", [(X_V1, Y_HVDC, z), (RECT[0] - 0.45, Y_HVDC, z)]),
        ("dc", [(RECT[0] + 0.45, Y_HVDC, 0.3), (INV[0] - 0.45, Y_HVDC, 0.3)]),
        ("x2", [(INV[0] + 0.45, Y_HVDC, z), (X_PCC, Y_HVDC, z)]),
        ("xt", [(SG[0] - 0.75, Y_SG, z), (X_SGBUS, Y_SG, z),
                (XT[0] + 0.5, Y_SG, z), (XT[0] + 0.5, Y_SG, 0.45),
                (XT[0] - 0.5, Y_SG, 0.45), (XT[0] - 0.5, Y_SG, z),
                (X_PCC, Y_SG, z)]),
        ("x3", [(X_PCC, Y_LINE, z), (X_INF, Y_LINE, z)]),
    ]
    return paths


def path_powers(s: SceneState, names: Sequence[str]) -> np.ndarray:
    """Signed power (pu) along each flow path, in the path's drawn direction.

    Parameters
    ----------
    s : SceneState
        The instant drawn.
    names : sequence of str
        Path names from :func:`flow_path_points`.

    Returns
    -------
    numpy.ndarray, shape (len(names),)
        ``Pw`` split evenly over the collectors, ``Pw`` on ``x1``, ``Phvdc``
        on ``dc`` and ``x2`` (all 0 without HVDC), ``Pe`` on ``xt`` and
        ``Pline`` on ``x3``; an unknown (NaN) power is 0 (no markers move).
    """
    hv = 1.0 if s.hvdc else 0.0
    by_name = {"x1": hv * s.Pw, "dc": hv * s.Phvdc, "x2": hv * s.Phvdc, "xt": s.Pe, "x3": s.Pline}
    per_turbine = hv * s.Pw / len(TURBINES)
    out = [per_turbine if n.startswith("collector") else by_name[n] for n in names]
    return np.nan_to_num(np.array(out, dtype=float), nan=0.0)


def marker_size(p: float) -> float:
    """Radius (scene units) of a flow marker on a path carrying ``p`` pu (0: hidden)."""
    return 0.0 if abs(p) < FLOW_MIN_POWER else 0.06 + 0.05 * min(abs(p), 1.5)


def grid_symbol_segments() -> np.ndarray:
    """Line segments, shape (15, 2, 3), of the hatched pylon at the infinite bus."""
    gx, gy = X_INF + 0.7, Y_LINE
    hatch = []
    for k in range(6):
        z0 = 0.1 + 0.2 * k
        hatch.append([[gx - 0.35, gy, z0], [gx + 0.35, gy, z0 + 0.2]])
        hatch.append([[gx + 0.35, gy, z0], [gx - 0.35, gy, z0 + 0.2]])
    hatch += [[[gx - 0.35, gy, 0.1], [gx - 0.35, gy, 1.3]],
              [[gx + 0.35, gy, 0.1], [gx + 0.35, gy, 1.3]],
              [[X_INF, gy, Z_LINE], [gx - 0.35, gy, Z_LINE]]]
    return np.array(hatch)
