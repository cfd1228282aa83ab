"""Numbers typed by a person: parse exactly what was typed, or refuse it with a sentence.

The dashboard's number fields are plain text boxes; the browser sends what was
typed and this module decides, on the server, what it means. A browser number
box would "fix" the text itself (``1e9`` becomes 19, ``1,2`` becomes 12) and
the model would silently compute with a different value; here a text is either
read as the number it spells or refused with a message that names the field,
the text and the allowed range.

Accepted: an optional sign (``+``, ``-`` or the Unicode minus ``−``), digits
with at most one decimal point, an optional exponent (``1e-3``, ``1E3``),
spaces around. Refused: an empty box, a comma as decimal separator (the
message says to use a point), anything else that is not such a number
(``abc``, ``nan``, ``inf``, ``1_000``), and values outside the field's range.

:func:`format_number` writes the canonical text of a value; reading it back
gives exactly the same float (``repr`` round trip).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

__all__ = ["NumberSpec", "NumberInputError", "parse_number", "format_number", "refusal"]

_NUMBER = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
"""A decimal number as people write it (ASCII digits only; no ``_``, no ``nan``/``inf``)."""
_MINUS = {"\u2212": "-", "\u2013": "-"}
"""Characters read as a minus sign: the Unicode minus and the en dash some keyboards give."""


@dataclass(frozen=True)
class NumberSpec:
    """What one number field accepts.

    Attributes
    ----------
    label : str
        The field's name as the page shows it, e.g. ``"KA exciter gain"``.
    symbol : str
        The symbol in the range text, e.g. ``"KA"``.
    unit : str
        Unit shown after the range (``"pu"``, ``"s"``, ``""``).
    lo, hi : float
        The range's ends.
    lo_open, hi_open : bool
        Whether ``lo`` (``hi``) itself is excluded.
    reason : str
        Why the range is what it is (one clause, shown with a refusal).
    """

    label: str
    symbol: str
    unit: str
    lo: float
    hi: float
    lo_open: bool = False
    hi_open: bool = False
    reason: str = ""

    def contains(self, x: float) -> bool:
        """True when ``x`` lies in the range (NaN never does)."""
        above = x > self.lo if self.lo_open else x >= self.lo
        below = x < self.hi if self.hi_open else x <= self.hi
        return bool(above and below)

    def range_text(self) -> str:
        """The range as a person reads it, e.g. ``"0 < X3 ≤ 5 pu"``."""
        lo_sign = "<" if self.lo_open else "≤"
        hi_sign = "<" if self.hi_open else "≤"
        unit = f" {self.unit}" if self.unit else ""
        return (f"{_shown(self.lo)} {lo_sign} {self.symbol} {hi_sign} "
                f"{_shown(self.hi)}{unit}")


class NumberInputError(ValueError):
    """A typed text that is not accepted; the message is a sentence for a person."""


def _shown(x: float) -> str:
    """A number in a message: the canonical text with a real minus sign."""
    return format_number(x).replace("-", "−")


def format_number(value: float) -> str:
    """The canonical text of a finite number: ``repr`` without a trailing ``.0``.

    ``parse_number(format_number(x)) == x`` for every finite float ``x``.

    Raises
    ------
    ValueError
        For NaN or an infinity.
    """
    x = float(value)
    if not math.isfinite(x):
        raise ValueError(f"cannot write {x!r} into a number field; it takes finite numbers")
    text = repr(x)
    return text[:-2] if text.endswith(".0") else text


def _quoted(text: str) -> str:
    return f"“{text}”"


def _to_float(text: str, spec: NumberSpec | None) -> float:
    """The number ``text`` spells (sign and spaces normalised), or NumberInputError."""
    name = spec.label if spec is not None else "This field"
    wanted = f" in {spec.range_text()}" if spec is not None else ""
    s = text.strip()
    for k, v in _MINUS.items():
        s = s.replace(k, v)
    if not s:
        raise NumberInputError(f"{name}: the box is empty; type a number{wanted}.")
    if _NUMBER.fullmatch(s):
        return float(s)
    if "," in s and _NUMBER.fullmatch(s.replace(",", ".")):
        raise NumberInputError(
            f"{name}: {_quoted(text.strip())} has a comma; use a point as the decimal "
            f"separator ({s.replace(',', '.')}).")
    raise NumberInputError(
        f"{name}: {_quoted(text.strip())} is not a number; type a number{wanted}, "
        "written like 12, 0.5 or 1e-3.")


def parse_number(text: str, spec: NumberSpec | None = None) -> float:
    """Read a typed number and check it against a field's range.

    Parameters
    ----------
    text : str
        What the person typed.
    spec : NumberSpec, optional
        The field; without it only the number itself is checked.

    Returns
    -------
    float
        Exactly the value the text spells.

    Raises
    ------
    NumberInputError
        With a sentence naming the field, the text and the allowed range.
    """
    x = _to_float(str(text), spec)
    if spec is None:
        if not math.isfinite(x):
            raise NumberInputError(f"{_quoted(text.strip())} is too large to be a number here.")
        return x
    if not (math.isfinite(x) and spec.contains(x)):
        why = f" ({spec.reason})" if spec.reason else ""
        raise NumberInputError(
            f"{spec.label}: {_quoted(str(text).strip())} is outside the allowed range "
            f"{spec.range_text()}{why}.")
    return x


def refusal(message: str, spec: NumberSpec, kept: float) -> str:
    """A refusal's message with the value that stays in force, e.g. for the page.

    Parameters
    ----------
    message : str
        The :class:`NumberInputError`'s sentence.
    spec : NumberSpec
    kept : float
        The last valid value.
    """
    unit = f" {spec.unit}" if spec.unit else ""
    return f"{message} The last valid value, {_shown(kept)}{unit}, stays in force."
