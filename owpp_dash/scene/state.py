"""What the diagram draws: one instant (:class:`SceneState`) or a run over time.

Pure data, no viser: :class:`SceneState` is one operating point or sample of
a simulation, :class:`Run` holds samples over time and interpolates between
them, :func:`voltage_color` maps a bus voltage to its colour.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = [
    "COLOR_HIGH",
    "COLOR_LIMIT",
    "COLOR_LOW",
    "COLOR_NOMINAL",
    "DEFAULT_STATE",
    "FAULT_LOCATIONS",
    "FIELD_ALIASES",
    "NUMERIC_FIELDS",
    "RUN_SERIES_FIELDS",
    "VDC_NOMINAL",
    "Run",
    "SceneInputError",
    "SceneState",
    "voltage_color",
]

class SceneInputError(ValueError):
    """A state, run or playback setting the diagram cannot draw (the message says which limit)."""


#: Where a fault can be drawn (``SceneState.fault``), besides ``None``.
FAULT_LOCATIONS: tuple[str, ...] = ("pcc", "infinite_bus")

#: Colour of a bus at nominal voltage, and at -span / +span deviation (RGB).
COLOR_NOMINAL: tuple[int, int, int] = (96, 104, 118)
COLOR_LOW: tuple[int, int, int] = (24, 92, 230)
COLOR_HIGH: tuple[int, int, int] = (226, 36, 36)

#: Colour of equipment at a limit (a glow).
COLOR_LIMIT: tuple[int, int, int] = (255, 120, 0)

#: Nominal DC voltage (pu) used to colour the cable.
VDC_NOMINAL: float = 2.0

#: Quantities that change during any run and that a simulator may not record:
#: a run mapping without them draws them as unknown (NaN, "—" in the labels)
#: instead of freezing the operating point's value.
RUN_SERIES_FIELDS: tuple[str, ...] = ("Pline", "Qe")

#: Other keys a run mapping may use for a field (field -> accepted keys, in order).
#: ``P3`` / ``P_line`` are the active power over X3 into the infinite bus.
FIELD_ALIASES: dict[str, tuple[str, ...]] = {"Pline": ("Pline", "P_line", "P3")}


@dataclass(frozen=True)
class SceneState:
    """One instant of the system, as the diagram draws it.

    Everything is per unit, angles in rad. Powers are positive in the
    direction of the drawn arrows: from the wind farm into the rectifier
    (``Pw``), from the inverter into the PCC (``Phvdc``), from the SG into
    the PCC (``Pe``) and from the PCC into the infinite bus (``Pline``).

    Parameters
    ----------
    delta : float
        SG load angle, rad, measured from the infinite bus.
    Pe, Qe : float
        SG electrical active and reactive power, pu.
    Vt : float
        SG terminal voltage magnitude, pu.
    Vm : float
        PCC voltage magnitude, pu.
    VB : float
        Infinite-bus voltage magnitude, pu (0 during a fault there).
    Pw, Qw : float
        Wind-farm active and reactive power, pu.
    V1 : float
        Wind-farm terminal voltage magnitude, pu.
    Vdc : float
        DC-link voltage, pu (nominal 2.0).
    Phvdc, Qhvdc : float
        Active and reactive power the inverter delivers to the PCC, pu.
    Pline : float
        Active power in the line X3 from the PCC to the infinite bus, pu.
    fault : {None, "pcc", "infinite_bus"}
        Bus with a three-phase fault on it at this instant.
    hvdc : bool
        Whether the HVDC link and the wind farm exist (the SG-only system
        otherwise; the offshore part is hidden).
    limit_generator, limit_rectifier, limit_inverter, limit_wind : float
        1 while a limit acts on that equipment at this instant (the exciter's
        ceiling, or a damping controller's command clipped at that actuator),
        else 0: the diagram makes the equipment glow and names the limit.
    """

    delta: float
    Pe: float
    Qe: float
    Vt: float
    Vm: float
    VB: float
    Pw: float
    Qw: float
    V1: float
    Vdc: float
    Phvdc: float
    Qhvdc: float
    Pline: float
    limit_generator: float = 0.0
    limit_rectifier: float = 0.0
    limit_inverter: float = 0.0
    limit_wind: float = 0.0
    fault: str | None = None
    hvdc: bool = True

    def __post_init__(self) -> None:
        if self.fault is not None and self.fault not in FAULT_LOCATIONS:
            raise SceneInputError(f"fault must be None or one of {FAULT_LOCATIONS}, got {self.fault!r}")


#: The float fields of :class:`SceneState`, in order.
NUMERIC_FIELDS: tuple[str, ...] = tuple(
    f.name for f in dataclasses.fields(SceneState) if f.name not in ("fault", "hvdc")
)

#: A quiet default, used to fill fields a run does not provide.
DEFAULT_STATE = SceneState(
    delta=0.0, Pe=0.0, Qe=0.0, Vt=1.0, Vm=1.0, VB=1.0, Pw=0.0, Qw=0.0, V1=1.0,
    Vdc=VDC_NOMINAL, Phvdc=0.0, Qhvdc=0.0, Pline=0.0, fault=None, hvdc=True,
)


def voltage_color(
    v: float, nominal: float = 1.0, span: float = 0.1
) -> tuple[int, int, int]:
    """Colour for a voltage magnitude by its deviation from nominal.

    Linear from :data:`COLOR_LOW` (blue, at ``nominal - span`` and below)
    through :data:`COLOR_NOMINAL` (slate grey, at ``nominal``) to
    :data:`COLOR_HIGH` (red, at ``nominal + span`` and above).

    Parameters
    ----------
    v : float
        Voltage magnitude, pu.
    nominal : float, optional
        Nominal voltage, pu.
    span : float, optional
        Deviation (pu) at which the colour saturates; must be positive.

    Returns
    -------
    tuple of int
        RGB, each in 0..255. Red minus blue is non-decreasing in ``v``.
    """
    if span <= 0:
        raise SceneInputError("span must be positive")
    x = (float(v) - nominal) / span
    if math.isnan(x):  # not known (a run that does not record it): nominal grey
        return COLOR_NOMINAL
    if not math.isfinite(x):
        x = -1.0 if x < 0 or math.isnan(x) else 1.0
    x = min(1.0, max(-1.0, x))
    end = COLOR_HIGH if x >= 0 else COLOR_LOW
    a = abs(x)
    return tuple(int(round(m + a * (e - m))) for m, e in zip(COLOR_NOMINAL, end, strict=True))


_FAULT_CODES: dict[str | None, int] = {None: 0, "pcc": 1, "infinite_bus": 2}
_FAULT_NAMES: tuple[str | None, ...] = (None, "pcc", "infinite_bus")


def _fault_code(value: Any) -> int:
    if value is None:
        return 0
    if isinstance(value, (bool, np.bool_)):
        raise SceneInputError("a fault is named by its bus, not by a bool")
    if isinstance(value, (int, np.integer)):
        if 0 <= int(value) < len(_FAULT_NAMES):
            return int(value)
        raise SceneInputError(f"fault code must be 0, 1 or 2, got {value}")
    if isinstance(value, float) and math.isnan(value):
        return 0
    name = str(value).strip().lower()
    if name in ("", "none", "no", "off"):
        return 0
    if name not in _FAULT_CODES:
        raise SceneInputError(f"unknown fault location {value!r}; use one of {FAULT_LOCATIONS}")
    return _FAULT_CODES[name]


def _columns_from_mapping(
    states: Mapping[str, Any], n: int, base: SceneState
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(values (n, F), fault codes (n,), hvdc (n,)) from arrays keyed by field name."""
    values = np.empty((n, len(NUMERIC_FIELDS)), dtype=float)
    for j, name in enumerate(NUMERIC_FIELDS):
        key = next((k for k in FIELD_ALIASES.get(name, (name,)) if k in states), None)
        if key is not None:
            col = np.asarray(states[key], dtype=float).reshape(-1)
            if col.size != n:
                raise SceneInputError(f"{key!r} has {col.size} samples, t has {n}")
            values[:, j] = col
        elif name in RUN_SERIES_FIELDS:
            values[:, j] = np.nan
        else:
            values[:, j] = getattr(base, name)
    fault_in = states.get("fault", None)
    if fault_in is None:
        faults = np.full(n, _FAULT_CODES[base.fault], dtype=np.int8)
    elif isinstance(fault_in, str):
        faults = np.full(n, _fault_code(fault_in), dtype=np.int8)
    else:
        seq = list(np.asarray(fault_in, dtype=object).reshape(-1))
        if len(seq) != n:
            raise SceneInputError(f"'fault' has {len(seq)} samples, t has {n}")
        faults = np.array([_fault_code(v) for v in seq], dtype=np.int8)
    hv = np.asarray(states.get("hvdc", base.hvdc), dtype=bool).reshape(-1)
    if hv.size == 1:
        hv = np.full(n, bool(hv[0]))
    elif hv.size != n:
        raise SceneInputError(f"'hvdc' has {hv.size} samples, t has {n}")
    return values, faults, hv


def _columns_from_states(
    states: Sequence[SceneState], n: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(values (n, F), fault codes (n,), hvdc (n,)) from one SceneState per sample."""
    seq = list(states)
    if len(seq) != n:
        raise SceneInputError(f"{len(seq)} states for {n} times")
    values = np.array([[getattr(s, name) for name in NUMERIC_FIELDS] for s in seq], dtype=float)
    faults = np.array([_FAULT_CODES[s.fault] for s in seq], dtype=np.int8)
    hv = np.array([s.hvdc for s in seq], dtype=bool)
    return values.reshape(n, len(NUMERIC_FIELDS)), faults, hv


class Run:
    """A simulation to play back: samples of :class:`SceneState` over time.

    Parameters
    ----------
    t : array_like, shape (n,)
        Sample times, s, non-decreasing, n >= 1.
    states : list of SceneState or mapping of str to array_like
        Either one state per sample, or arrays of shape (n,) keyed by the
        field names of :class:`SceneState`. A mapping may hold other keys
        (they are ignored, so a simulator's output dict can be passed
        directly) and may lack fields, which are then taken from ``base``,
        except those of :data:`RUN_SERIES_FIELDS` (``Pline``, ``Qe``), which
        change in any run and are then NaN (drawn as unknown, "—"). The line
        power ``Pline`` may also be given as ``"P_line"`` or ``"P3"``.
        ``"fault"`` holds per-sample bus names (``None``/``""`` for no fault,
        ``"pcc"``, ``"infinite_bus"``) or codes 0/1/2; ``"hvdc"`` may be a
        scalar or per-sample booleans.
    base : SceneState, optional
        Values for the fields a mapping does not provide.

    Notes
    -----
    :meth:`at` interpolates the numeric fields linearly between samples and
    holds ``fault`` and ``hvdc`` from the last sample at or before the time
    (zero-order hold), so a fault starts and ends exactly at its samples.
    """

    def __init__(
        self,
        t: np.ndarray | Sequence[float],
        states: Sequence[SceneState] | Mapping[str, Any],
        *,
        base: SceneState | None = None,
    ) -> None:
        tt = np.asarray(t, dtype=float).reshape(-1)
        if tt.size == 0:
            raise SceneInputError("a run needs at least one sample")
        if not np.all(np.isfinite(tt)) or np.any(np.diff(tt) < 0):
            raise SceneInputError("t must be finite and non-decreasing")
        base = DEFAULT_STATE if base is None else base
        if isinstance(states, Mapping):
            values, faults, hv = _columns_from_mapping(states, tt.size, base)
        else:
            values, faults, hv = _columns_from_states(states, tt.size)
        self.t: np.ndarray = tt
        self.values: np.ndarray = values
        self.faults: np.ndarray = faults
        self.hvdc: np.ndarray = hv

    @property
    def t_start(self) -> float:
        """First sample time, s."""
        return float(self.t[0])

    @property
    def t_end(self) -> float:
        """Last sample time, s."""
        return float(self.t[-1])

    def __len__(self) -> int:
        return int(self.t.size)

    def _index(self, tq: float) -> int:
        """Index of the last sample at or before ``tq`` (clipped to the run)."""
        i = int(np.searchsorted(self.t, tq, side="right")) - 1
        return min(max(i, 0), self.t.size - 1)

    def at(self, tq: float) -> SceneState:
        """The state at time ``tq`` (clipped to the run's span).

        Parameters
        ----------
        tq : float
            Time, s.

        Returns
        -------
        SceneState
            Numeric fields linearly interpolated, ``fault``/``hvdc`` held.
        """
        tq = min(max(float(tq), self.t_start), self.t_end)
        i = self._index(tq)
        if i + 1 < self.t.size and self.t[i + 1] > self.t[i]:
            w = (tq - self.t[i]) / (self.t[i + 1] - self.t[i])
            row = self.values[i] + w * (self.values[i + 1] - self.values[i])
        else:
            row = self.values[i]
        kw = {name: float(v) for name, v in zip(NUMERIC_FIELDS, row, strict=True)}
        return SceneState(**kw, fault=_FAULT_NAMES[self.faults[i]], hvdc=bool(self.hvdc[i]))

    def fault_between(self, t0: float, t1: float) -> str | None:
        """The first fault held at any time in ``[t0, t1]``, or ``None``.

        Used by playback so that a fault shorter than one frame is still
        drawn.
        """
        lo, hi = (t0, t1) if t0 <= t1 else (t1, t0)
        i0 = self._index(lo)
        i1 = self._index(hi)
        seg = self.faults[i0 : i1 + 1]
        nz = np.flatnonzero(seg)
        return None if nz.size == 0 else _FAULT_NAMES[int(seg[nz[0]])]
