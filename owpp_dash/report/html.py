"""The report's HTML: self-contained pages (plotly.js embedded or beside them) and the index."""

from __future__ import annotations

import html
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from owpp_dash.figures import to_go

__all__ = ["PAGE", "page", "figure_divs", "write_page", "write_text"]

PAGE = """<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{title}</title>
<style>body{{font-family:sans-serif;max-width:1200px;margin:1em auto;padding:0 1em}}
table{{border-collapse:collapse;margin:1em 0}}td,th{{border:1px solid #ccc;padding:2px 8px;
text-align:right}}th{{background:#f4f4f4}}td:first-child,th:first-child{{text-align:left}}</style>
</head><body>{back}<h1>{title}</h1>
{intro}
{body}
</body></html>
"""

_BACK = '<p><a href="index.html">&larr; index</a></p>'


def page(title: str, body: str, intro: str = "", *, back: bool = True) -> str:
    """A complete HTML page (``title`` is escaped; ``intro`` and ``body`` are HTML)."""
    return PAGE.format(title=html.escape(title), intro=intro, body=body, back=_BACK if back else "")


def figure_divs(figures: Sequence[dict[str, Any]], plotlyjs: str) -> list[str]:
    """Each figure spec, validated by plotly, as an HTML fragment.

    With ``plotlyjs="inline"`` the first fragment embeds plotly.js; with
    ``"directory"`` it loads ``plotly.min.js`` from beside the page.
    """
    if plotlyjs not in ("inline", "directory"):
        raise ValueError(f"plotlyjs must be 'inline' or 'directory', not {plotlyjs!r}")
    parts = []
    for k, spec in enumerate(figures):
        js: bool | str = (k == 0) if plotlyjs == "inline" else ("directory" if k == 0 else False)
        parts.append(to_go(spec).to_html(full_html=False, include_plotlyjs=js,
                                         default_height="560px"))
    return parts


def write_text(out: Path, name: str, text: str) -> str:
    """Write ``text`` to ``out / name`` (a plain file name: no directory part); returns ``name``."""
    if Path(name).name != name or name in ("", ".", ".."):
        raise ValueError(f"report files are written directly under --out; {name!r} is not a file name")
    (out / name).write_text(text, encoding="utf-8")
    return name


def write_page(out: Path, name: str, title: str, figures: Sequence[dict[str, Any]], *,
               intro: str = "", tables: Sequence[str] = (), plotlyjs: str = "inline") -> str:
    """Write ``out/name.html`` with the figures and HTML tables; returns the file name."""
    if plotlyjs == "directory" and figures and not (out / "plotly.min.js").exists():
        from plotly.offline import get_plotlyjs

        write_text(out, "plotly.min.js", get_plotlyjs())
    body = "\n".join(figure_divs(figures, plotlyjs)) + "\n".join(tables)
    return write_text(out, f"{name}.html", page(title, body, intro))
