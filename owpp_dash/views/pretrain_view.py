"""What the run status line says while the neural controller is pre-trained.

:func:`pretrain_text` turns the pre-training's progress report (fraction
done, what it is doing) and the time elapsed into the status line: the
fraction, the time elapsed and an estimate of the time left from the rate
measured so far (:func:`time_left`). Nothing here knows about viser or threads.
"""

from __future__ import annotations

import math

__all__ = ["MIN_FRACTION", "pretrain_text", "time_left"]

MIN_FRACTION = 0.05
"""Fraction of the pre-training done before the time left is estimated (earlier rates
include one-off costs such as loading the optimiser)."""


def time_left(fraction: float, elapsed: float) -> float | None:
    """Seconds left at the rate so far, ``elapsed (1 − f) / f``; None before :data:`MIN_FRACTION`."""
    if not (fraction >= MIN_FRACTION and elapsed > 0.0 and math.isfinite(elapsed)):
        return None
    return elapsed * (1.0 - min(fraction, 1.0)) / fraction


def _seconds(s: float) -> str:
    return f"{s:.0f} s" if s < 90 else f"{s / 60:.1f} min"


def pretrain_text(fraction: float, elapsed: float, message: str) -> str:
    """The run status line while the neural controller is pre-trained.

    Parameters
    ----------
    fraction : float
        Fraction of the pre-training done, 0-1 (from its progress callback).
    elapsed : float
        Seconds since pre-training started.
    message : str
        What it is doing (e.g. "identifier epoch 600 of 1500").

    Returns
    -------
    str
        Markdown, e.g. "Pre-training the neural controller for this operating
        point: 40 % (identifier epoch 600 of 1500) — 8 s elapsed, about 12 s
        left." Before :data:`MIN_FRACTION` it says the time left is still
        being estimated.
    """
    left = time_left(fraction, elapsed)
    rest = ("estimating the time left" if left is None
            else f"about {_seconds(left)} left at the rate so far")
    return (f"_Pre-training the neural controller for this operating point (no stored weights "
            f"for it): **{100.0 * fraction:.0f} %** ({message}) — {_seconds(elapsed)} elapsed, "
            f"{rest}. Stop cancels it._")
