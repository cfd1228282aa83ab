"""Read the markdown tables that the docs mark with ``<!-- prefix:key -->`` (for doc-vs-model tests)."""

from __future__ import annotations

import re


def marked_table(text: str, marker: str) -> tuple[list[str], list[list[str]]]:
    """(columns, rows) of the first markdown table after ``marker`` in ``text``.

    Cells are stripped; an escaped ``\\|`` inside a cell is a literal bar.
    """
    lines = text.split(marker, 1)[1].splitlines()
    start = next(i for i, ln in enumerate(lines) if ln.startswith("|"))
    table = []
    for ln in lines[start:]:
        if not ln.startswith("|"):
            break
        table.append([c.strip().replace("\\|", "|") for c in re.split(r"(?<!\\)\|", ln.strip())[1:-1]])
    return table[0], table[2:]
