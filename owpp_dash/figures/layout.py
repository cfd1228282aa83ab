"""Composing figures: several single-panel specs laid out as the panels of one figure.

The report shows, for example, three measure bar charts above each other or
the four signals of a simulation in a grid; each panel is drawn by the same
builder the dashboard uses, and :func:`panels` only moves it into its place.
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from typing import Any

from .base import FigureSpec, base_layout

__all__ = ["panels"]

_REF_DEFAULT = {"x": "x", "y": "y"}   # plotly's default reference of annotations and shapes


def _remap_ref(ref: str | None, letter: str, sfx: str) -> str:
    """A panel's axis reference ("x", "x domain", "paper", default) in the composed figure."""
    ref = ref or _REF_DEFAULT[letter]
    if ref == letter:
        return f"{letter}{sfx}"
    if ref in ("paper", f"{letter} domain"):
        return f"{letter}{sfx} domain"
    raise ValueError(f"a panel may only refer to its own axes, not {ref!r}")


def _place(obj: dict[str, Any], sfx: str) -> dict[str, Any]:
    out = copy.deepcopy(obj)
    out["xref"] = _remap_ref(obj.get("xref"), "x", sfx)
    out["yref"] = _remap_ref(obj.get("yref"), "y", sfx)
    return out


def _domains(n: int, gap: float) -> list[tuple[float, float]]:
    w = (1.0 - gap * (n - 1)) / n
    return [(min(1.0, k * (w + gap)), min(1.0, k * (w + gap) + w)) for k in range(n)]


def _traces(spec: FigureSpec, sfx: str, shown: set[str]) -> list[dict[str, Any]]:
    out = []
    for tr in spec["data"]:
        if tr.get("xaxis", "x") != "x" or tr.get("yaxis", "y") != "y":
            raise ValueError("panels() composes single-panel figures only")
        t = copy.deepcopy(tr)
        t["xaxis"], t["yaxis"] = f"x{sfx}", f"y{sfx}"
        key = str(t.get("legendgroup", t.get("name", "")))
        if t.get("showlegend", True) and key in shown:
            t["showlegend"] = False
        elif t.get("showlegend", True) and key:
            shown.add(key)
        out.append(t)
    return out


def panels(
    specs: Sequence[FigureSpec],
    *,
    title: str,
    cols: int = 1,
    shared_x: bool = False,
    height: int | None = None,
    gap: tuple[float, float] = (0.08, 0.09),
) -> FigureSpec:
    """Lay single-panel figure specs out as the panels of one figure, row by row.

    Each panel keeps its traces, axes (type, titles, ranges), annotations and
    shapes; its own title becomes a heading above the panel. A legend entry
    shown in an earlier panel (same legend group or name) is not repeated.

    Parameters
    ----------
    specs : sequence of dict
        Single-panel specs (traces on axes ``x``/``y`` only).
    title : str
        Title of the composed figure.
    cols : int
        Panels per row.
    shared_x : bool
        Every x axis follows the first one (zoom together); only the bottom
        row keeps its tick labels and title.
    height : int, optional
        Figure height, px.
    gap : (float, float)
        Horizontal and vertical gaps between panels, fractions of the figure.

    Returns
    -------
    dict
        Plotly figure spec.
    """
    if not specs or cols < 1:
        raise ValueError("panels() needs at least one spec and cols >= 1")
    nrows = -(-len(specs) // cols)
    xdom, ydom = _domains(cols, gap[0]), _domains(nrows, gap[1])[::-1]
    layout = base_layout(title, height_hint=height)
    ann, shapes, data, shown = layout.setdefault("annotations", []), [], [], set()
    for k, spec in enumerate(specs):
        sfx, (r, c) = ("" if k == 0 else str(k + 1)), divmod(k, cols)
        lay = spec["layout"]
        data += _traces(spec, sfx, shown)
        xa, ya = copy.deepcopy(lay.get("xaxis", {})), copy.deepcopy(lay.get("yaxis", {}))
        xa.update(domain=list(xdom[c]), anchor=f"y{sfx}")
        ya.update(domain=list(ydom[r]), anchor=f"x{sfx}")
        if shared_x and k > 0:
            xa["matches"] = "x"
        if shared_x and r < nrows - 1 and k + cols < len(specs):
            xa.update(showticklabels=False)
            xa.pop("title", None)
        layout[f"xaxis{sfx}"], layout[f"yaxis{sfx}"] = xa, ya
        ann += [_place(a, sfx) for a in lay.get("annotations", [])]
        shapes += [_place(s, sfx) for s in lay.get("shapes", [])]
        heading = lay.get("title", {}).get("text", "")
        if heading:
            ann.append({"text": heading, "xref": f"x{sfx} domain", "yref": f"y{sfx} domain",
                        "x": 0.5, "y": 1.0, "xanchor": "center", "yanchor": "bottom",
                        "showarrow": False, "font": {"size": 12}})
        for key in ("barmode", "legend"):
            if key in lay:
                layout.setdefault(key, copy.deepcopy(lay[key]))
        layout["showlegend"] = layout["showlegend"] or bool(lay.get("showlegend"))
    layout["shapes"] = shapes
    return {"data": data, "layout": layout}
