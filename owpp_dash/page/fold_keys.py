"""Folds (viser folders) that work from the keyboard: focusable, Enter or Space toggles.

viser draws a folder's title as a clickable ``<div>`` with no tab stop, so a
keyboard user cannot open *Share this view*, *Operating point* or
*Simulation*. A page script (:data:`FOLD_KEYS_JS`) gives every folder title,
present and future, ``tabindex="0"``, ``role="button"`` and an
``aria-expanded`` that follows it, and turns Enter and Space on it into the
click viser listens for. The titles are found by their chevron icon (the
only ``tabler-icon-chevron-up``/``-down`` in a folder's title).
"""

from __future__ import annotations

from typing import Any

from owpp_dash.page.page_script import run_script

FOLD_KEYS_JS: str = """
if (!window.__owppFoldKeys) {
  window.__owppFoldKeys = true;
  const CHEVRON = 'svg.tabler-icon-chevron-down, svg.tabler-icon-chevron-up';
  const mark = () => {
    for (const icon of document.querySelectorAll(CHEVRON)) {
      const title = icon.parentElement;
      if (!title || title.style.cursor !== 'pointer') continue;
      title.setAttribute('aria-expanded',
                         String(icon.classList.contains('tabler-icon-chevron-up')));
      if (title.dataset.owppFold) continue;
      title.dataset.owppFold = '1';
      title.tabIndex = 0;
      title.setAttribute('role', 'button');
      title.addEventListener('keydown', (e) => {
        if (e.key !== 'Enter' && e.key !== ' ') return;
        e.preventDefault();
        title.click();
      });
    }
  };
  mark();
  new MutationObserver(mark).observe(document.body, {childList: true, subtree: true});
}
"""
"""The page script (idempotent)."""


def install(client: Any) -> None:
    """Send :data:`FOLD_KEYS_JS` to one browser (a ``viser.ClientHandle``)."""
    run_script(client, FOLD_KEYS_JS)
