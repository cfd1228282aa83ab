"""Clear errors for calls in a form a function does not take (issue 22).

``linearize(op)``, ``jacobians(op)`` and ``simulate(op, scenario, controller=None, *, ...)``
take the operating point, which carries the parameters and options it was solved
with. Their old forms ``linearize(params, op, options)`` and ``simulate(params, op,
scenario, controller, options)`` repeated those and were removed; a call in an old
form, or with something other than an operating point first, raises
:class:`CallFormError` naming the call to write instead.
"""

from __future__ import annotations

import functools
import inspect
from collections.abc import Callable
from typing import Any, TypeVar

from .equilibrium import OperatingPoint
from .params import SystemParams

F = TypeVar("F", bound=Callable[..., Any])

__all__ = ["CallFormError", "require_operating_point", "takes_only"]


class CallFormError(TypeError):
    """A call in a form the function does not take (an old, removed form, or the wrong
    kind of first argument); the message names the call to write."""


def require_operating_point(value: object, new_call: str) -> OperatingPoint:
    """``value`` if it is an :class:`OperatingPoint`, else a :class:`CallFormError`.

    Parameters
    ----------
    value : object
        The first argument given.
    new_call : str
        The call to write, e.g. ``"linearize(op)"``.
    """
    if isinstance(value, OperatingPoint):
        return value
    if isinstance(value, SystemParams):
        raise CallFormError(
            f"{new_call} takes the operating point first, got SystemParams: the old form with "
            f"the params first was removed (the point carries its params and options); "
            f"drop the params and call {new_call}")
    raise CallFormError(f"{new_call} needs an OperatingPoint (from solve_operating_point), "
                        f"got {type(value).__name__}")


def takes_only(new_call: str) -> Callable[[F], F]:
    """Decorate a function so that arguments its signature does not take raise
    :class:`CallFormError` naming ``new_call`` (the signature stays the function's own:
    ``inspect.signature`` and ``help`` show it).
    """
    def decorate(f: F) -> F:
        sig = inspect.signature(f)

        @functools.wraps(f)
        def checked(*args: Any, **kwargs: Any) -> Any:
            try:
                sig.bind(*args, **kwargs)
            except TypeError as e:
                raise CallFormError(f"{f.__name__}(): {e}; the old forms with params and options "
                                    f"were removed, call {new_call}") from None
            return f(*args, **kwargs)

        return checked  # type: ignore[return-value]

    return decorate
