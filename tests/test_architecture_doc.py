"""docs/architecture.md's tour matches the tree, file for file.

Each package of ``owpp_model`` and ``owpp_dash`` has a section (a ``### `pkg/```
heading under ``## owpp_model`` / ``## owpp_dash``; top-level modules sit before
the first heading). Every module of the tree must be named (```name.py``` or
```sub/name.py```) in its package's section, and every module a section names
must exist in that package: a module added, moved or renamed without the tour
fails here.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "architecture.md"
PACKAGES = ("owpp_model", "owpp_dash")


def _sections() -> dict[tuple[str, str], str]:
    """(top package, first-level subpackage or "") -> the text of its part of the tour."""
    text = DOC.read_text(encoding="utf-8")
    out: dict[tuple[str, str], str] = {}
    parts = re.split(r"^## (owpp_model|owpp_dash)\b.*$", text, flags=re.M)
    for top, body in zip(parts[1::2], parts[2::2], strict=True):
        body = re.split(r"^## ", body, maxsplit=1, flags=re.M)[0]
        chunks = re.split(r"^### `([\w]+)/`.*$", body, flags=re.M)
        out[(top, "")] = chunks[0]
        for sub, chunk in zip(chunks[1::2], chunks[2::2], strict=True):
            out[(top, sub)] = chunk
    return out


SECTIONS = _sections()


def _modules() -> list[tuple[str, str, str]]:
    """(top, subpackage or "", path inside the subpackage) for every module but a package's __init__."""
    out = []
    for top in PACKAGES:
        for path in sorted((ROOT / top).rglob("*.py")):
            rel = path.relative_to(ROOT / top)
            if path.name == "__init__.py" and len(rel.parts) > 1:
                continue
            sub = rel.parts[0] if len(rel.parts) > 1 else ""
            inner = "/".join(rel.parts[1:]) if sub else rel.parts[0]
            out.append((top, sub, inner))
    return out


def _named(section: str, inner: str) -> bool:
    if f"`{inner}`" in section:
        return True
    head, _, leaf = inner.rpartition("/")
    # a nested package's row: `neural/` ... `adaptive.py`
    return bool(head) and any(f"`{head}/`" in line and f"`{leaf}`" in line for line in section.splitlines())


def test_the_tour_has_a_section_for_every_package() -> None:
    subs = {(top, p.name) for top in PACKAGES for p in (ROOT / top).iterdir()
            if p.is_dir() and (p / "__init__.py").is_file()}
    assert subs <= set(SECTIONS), sorted(subs - set(SECTIONS))


@pytest.mark.parametrize(("top", "sub", "inner"), _modules())
def test_every_module_is_in_its_packages_section(top: str, sub: str, inner: str) -> None:
    assert _named(SECTIONS.get((top, sub), ""), inner), f"{top}/{sub}/{inner} is not in the tour"


def test_every_module_the_tour_names_exists() -> None:
    missing = []
    for (top, sub), text in SECTIONS.items():
        base = ROOT / top / sub
        for name in re.findall(r"`((?:[\w]+/)*[\w]+\.py)\b", text):
            if "/" in name and not (base / name).is_file() and (ROOT / name).is_file():
                continue                                  # a repository path (scripts/...)
            if not ((base / name).is_file() or any(base.rglob(Path(name).name))):
                missing.append(f"{top}/{sub}: {name}")
    assert not missing, missing
