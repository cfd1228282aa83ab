"""What a model parameter may be: the errors a bad value raises and the range check.

Shared by :mod:`owpp_model.model.params` (the system parameters) and
:mod:`owpp_model.model.options` (the model options); :mod:`owpp_model.model.params`
re-exports every name.
"""

from __future__ import annotations

import math

__all__ = ["KEY_OMIT_DEFAULT", "EXCITER_MEANING", "ParameterError", "ExciterSettingError",
           "check_range"]


KEY_OMIT_DEFAULT = "owpp_key_omit_default"
"""Dataclass field metadata flag: the field was added after weights were shipped and, at its
default value, changes nothing the weights depend on, so cache keys leave it out
(:func:`owpp_model.controllers.pretrain.weights.canonical`)."""
class ParameterError(ValueError):
    """A parameter or operating condition that is not a finite number in its physical range."""


class ExciterSettingError(ParameterError):
    """An exciter setting (gain KA, time constant TA, ceiling Efd_min/Efd_max) a static exciter
    cannot have; the message names the setting and its limit."""


EXCITER_MEANING: dict[str, str] = {
    "KA": "the exciter gain KA, pu/pu, 0 for manual excitation (the field voltage held at its "
          "operating value)",
    "TA": "the exciter time constant TA, s",
}
"""What the exciter fields are, for the sentence of an :class:`ExciterSettingError`."""

def check_range(owner: str, name: str, value: object, lo: float, hi: float) -> None:
    """Raise :class:`ParameterError` unless ``value`` is a finite real in [lo, hi]."""
    ok_type = isinstance(value, (int, float)) and not isinstance(value, bool)
    err = ExciterSettingError if name in EXCITER_MEANING else ParameterError
    if not ok_type or not math.isfinite(value):  # type: ignore[arg-type]
        raise err(f"{owner}.{name} must be a finite number, got {value!r}")
    if not lo <= value <= hi:  # type: ignore[operator]
        what = f": {EXCITER_MEANING[name]}" if name in EXCITER_MEANING else ""
        raise err(f"{owner}.{name} = {value!r} is outside its physical range "
                  f"[{lo:g}, {hi:g}]{what}")
