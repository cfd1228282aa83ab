"""Errors as sentences for a person; the details go to the log.

Everything the page says about a failure goes through :func:`user_message`
(an exception) or :func:`person_text` (a message a result carries). Known
failures become a sentence that says what is wrong and what to do; a model
message that is already such a sentence passes unchanged; anything else
becomes a generic sentence ("… failed unexpectedly; the details are in the
server log"). The page never shows a Python class name, a function name, a
traceback or the words "internal check": :func:`is_for_a_person` is the test
of that, used here and by the tests that scan every message a session shows.

The full exception, with its traceback, is logged (``logging``): at DEBUG for
the expected ones shown as they are (an infeasible slider position is an
everyday event), INFO for known ones rewritten, WARNING for a model message
too technical to show, ERROR for an unexpected exception.
"""

from __future__ import annotations

import logging
import re
from collections.abc import Callable

import owpp_model as om
from owpp_dash.content import names

__all__ = ["user_message", "person_text", "is_for_a_person", "TECHNICAL",
           "LINEAR_FAULT", "UNBALANCED"]

log = logging.getLogger(__name__)

TECHNICAL = re.compile(
    r"Error\b|Exception\b|Traceback|internal check|simulate_linear|owpp_|\bt_end\b|"
    r"math (?:domain|range) error|could not convert|"  # Python's own ValueError texts
    r"\b[A-Za-z_][A-Za-z0-9_]*\(\)|"             # a call: simulate()
    r"\b[a-z]+_[a-z_]+\(|"                        # a snake_case function: pbh_measures(
    r"\b[A-Z][a-z0-9]+(?:[A-Z][a-z0-9]+)+\b|"     # a CamelCase class: SystemParams
    r'File "')
"""What a sentence for a person never contains (class and function names, tracebacks)."""

LINEAR_FAULT = ("The linear model cannot represent a fault (a three-phase fault is not a small "
                "disturbance); choose the nonlinear model in the Disturbance tab or a "
                "disturbance without a fault.")
"""What the page says when a fault is simulated with the linear model."""
UNBALANCED = ("No steady state could be balanced to the model's accuracy at this setting (an "
              "extreme parameter value makes the solution numerically meaningless); choose "
              "values nearer the defaults.")
"""What the page says when the solved point does not satisfy the state equations."""


def is_for_a_person(text: str) -> bool:
    """True when ``text`` contains none of :data:`TECHNICAL` (and is not empty)."""
    return bool(text.strip()) and TECHNICAL.search(text) is None


def _pair(m: re.Match[str]) -> str:
    inp, out = m.group(1), m.group(2)
    return (f"The pair {names.pair(inp, out)} cannot damp the EM mode: its residue is zero "
            "(the input does not move the mode or the output does not see it); choose "
            "another pair.")


def _field(m: re.Match[str]) -> str:
    return f"{m.group(1)} {m.group(2)}."


def _range(m: re.Match[str]) -> str:
    return (f"{m.group(1)} = {m.group(2)} is outside its physical range, {m.group(3)} to "
            f"{m.group(4)}; choose a value in it.")


def _late(m: re.Match[str]) -> str:
    return (f"The {m.group(1).lower()} at {m.group(2)} s is not before the end of the run "
            f"({m.group(3)} s); set it earlier or the simulated time longer.")


def _outlasts(m: re.Match[str]) -> str:
    return (f"The fault at {m.group(1)} s lasting {m.group(2)} cycles clears only after the end "
            f"of the run ({m.group(3)} s); shorten it, set it earlier or the simulated time "
            "longer.")


def _short(m: re.Match[str]) -> str:
    return f"The simulated time must be at least the integration step of {m.group(1)} s."


_RULES: tuple[tuple[type[BaseException], re.Pattern[str], Callable[[re.Match[str]], str]], ...] = (
    (om.InfeasibleOperatingPointError, re.compile(r"^internal check failed"),
     lambda _m: UNBALANCED),
    (ValueError, re.compile(r"three-phase fault is not a small disturbance"),
     lambda _m: LINEAR_FAULT),
    (ValueError, re.compile(r"^(\w+) → (\w+) cannot damp the EM mode: its residue is zero"),
     _pair),
    (ValueError, re.compile(r"^SystemParams\.(\w+) = (\S+) is outside its physical range "
                            r"\[(\S+), (\S+)\]"), _range),
    (ValueError, re.compile(r"^(?:SystemParams|ModelOptions)\.(\w+) (must [^(]*?)\.?$"), _field),
    (ValueError, re.compile(r"^(Step|Fault) at t = (\S+) s is not before the end t_end = (\S+) s"),
     _late),
    (ValueError, re.compile(r"^fault at t = (\S+) s lasting (\S+) cycles clears after "
                            r"t_end = (\S+) s"), _outlasts),
    (ValueError, re.compile(r"^dt must lie in \(0, min\(0\.05 s, t_end\)\], got (\S+)"), _short),
)
"""(exception type, pattern of its message, sentence) of the known failures."""


def user_message(exc: BaseException, *, action: str = "The computation") -> str:
    """The sentence the page shows for ``exc``; the exception itself goes to the log.

    Parameters
    ----------
    exc : BaseException
    action : str
        What failed, for the generic sentence (e.g. ``"The simulation"``).

    Returns
    -------
    str
        A known failure's sentence; a ``ValueError``'s own message when it is
        already a sentence for a person (:func:`is_for_a_person`); otherwise
        ``"<action> failed unexpectedly; the details are in the server log."``.
    """
    text = str(exc)
    for kind, pattern, sentence in _RULES:
        m = pattern.search(text)
        if isinstance(exc, kind) and m is not None:
            shown = sentence(m)
            log.info("%s: %s (shown as: %s)", type(exc).__name__, text, shown, exc_info=exc)
            return shown
    if isinstance(exc, ValueError) and is_for_a_person(text):
        log.debug("%s: %s", type(exc).__name__, text, exc_info=exc)
        return text
    generic = f"{action} failed unexpectedly; the details are in the server log."
    level = logging.WARNING if isinstance(exc, ValueError) else logging.ERROR
    log.log(level, "%s: %s: %s", action, type(exc).__name__, text, exc_info=exc)
    return generic


def person_text(text: str, *, action: str = "The computation") -> str:
    """A message a result carries (e.g. a run's status message), if it is for a person.

    Returns ``text`` when :func:`is_for_a_person`, else the generic sentence
    of :func:`user_message` (the text goes to the log).
    """
    if is_for_a_person(text):
        return text
    log.warning("%s: a message not fit for the page: %r", action, text)
    return f"{action} reported a problem; the details are in the server log."
