"""What an atlas study computes: every parameter in one frozen, hashable, serialisable spec.

The spec is checked once (:meth:`StudySpec.check`); a bad value raises
:class:`StudyArgumentError` naming the command-line argument and its valid
range, which ``owpp-study`` prints on one line before exiting with status 2.
Its canonical JSON (:meth:`StudySpec.to_json`) is what the result file
records and what :meth:`StudySpec.digest` hashes: a study resumes only into
chunks computed for the same digest and code version.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from dataclasses import dataclass, field

from ..atlas.grid import ATLAS_AXES
from ..atlas.small_signal import KNOWN_CONTROLLERS, SMALL_SIGNAL_CONTROLLERS
from ..atlas.transient import CCT_TOL_S, CCT_UPPER_S, FaultSpec
from ..model.dynamics import FAULTS
from ..model.options import ModelOptions
from ..model.params import LIGHT, OperatingConditions, SystemParams

__all__ = ["FORMAT_VERSION", "StudyArgumentError", "StudySpec"]

FORMAT_VERSION = 2
"""Version of the result file's layout (``docs/atlas.md``; 2: ``cct_s`` is the transient (first and
back swing) CCT, ``transient_stable``, ``swing_t_s``, ``cct_undecided`` and
``post_fault_zeta_min`` added)."""

CONTROLLER_TS = 0.01
"""Sample period of the atlas's lead-lags and PSS, s (the integration step must divide it)."""


class StudyArgumentError(ValueError):
    """A study parameter out of its range; ``argument`` is the command-line name."""

    def __init__(self, argument: str, message: str) -> None:
        super().__init__(f"{argument}: {message}")
        self.argument = argument


def _finite(v: object) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


@dataclass(frozen=True)
class StudySpec:
    """An atlas study.

    Attributes
    ----------
    x, y : {"Pw", "Qw", "P", "Vt"}
        The grid's axes.
    n_x, n_y : int
        Values per axis, 2 to 1000.
    x_range, y_range : (float, float) or None
        Axis ranges, pu; None: the feasible interval at ``base``.
    base : OperatingConditions
        The values of the two conditions not stepped.
    design : OperatingConditions or None
        Where the fixed PSS and lead-lag are designed; None: ``base``.
    controllers : tuple of str
        Of :data:`owpp_model.atlas.KNOWN_CONTROLLERS` (default the four of
        :data:`~owpp_model.atlas.SMALL_SIGNAL_CONTROLLERS`; ``neural_frozen`` and ``neural``,
        learning online, are optional: :data:`~owpp_model.atlas.small_signal.OPTIONAL_CONTROLLERS`).
    zeta : float
        Target damping ratio of the designs, in (0, 1).
    input, output : str
        The lead-lag's pair.
    pss_signal : {"omega", "Pe"}
    transient : bool
        Also run the fault (metrics) and the CCT bisection per cell and controller.
    fault : FaultSpec
    cct_tol, cct_upper : float
        CCT tolerance and upper bound, s.
    chunk_cells : int
        Cells per chunk (the unit of work, of storage and of resumption).
    params : SystemParams
    options : ModelOptions
    """

    x: str = "Pw"
    y: str = "P"
    n_x: int = 40
    n_y: int = 40
    x_range: tuple[float, float] | None = None
    y_range: tuple[float, float] | None = None
    base: OperatingConditions = LIGHT
    design: OperatingConditions | None = None
    controllers: tuple[str, ...] = SMALL_SIGNAL_CONTROLLERS
    zeta: float = 0.15
    input: str = "M2"
    output: str = "delta"
    pss_signal: str = "omega"
    transient: bool = False
    fault: FaultSpec = field(default_factory=FaultSpec)
    cct_tol: float = CCT_TOL_S
    cct_upper: float = CCT_UPPER_S
    chunk_cells: int = 40
    params: SystemParams = field(default_factory=SystemParams)
    options: ModelOptions = field(default_factory=ModelOptions)

    @property
    def design_point(self) -> OperatingConditions:
        """The design point (``design``, else ``base``)."""
        return self.design if self.design is not None else self.base

    def check(self) -> StudySpec:
        """Raise :class:`StudyArgumentError` for the first parameter out of range; return self."""
        self._check_grid()
        self._check_design()
        self._check_transient()
        if not (isinstance(self.chunk_cells, int) and 1 <= self.chunk_cells <= 100_000):
            raise StudyArgumentError("--chunk", f"cells per chunk must be an integer in [1, 100000], "
                                     f"got {self.chunk_cells!r}")
        return self

    def _check_grid(self) -> None:
        for arg, name in (("--x", self.x), ("--y", self.y)):
            if name not in ATLAS_AXES:
                raise StudyArgumentError(arg, f"must be one of {', '.join(ATLAS_AXES)}, got {name!r}")
        if self.x == self.y:
            raise StudyArgumentError("--y", f"must differ from --x, both are {self.x!r}")
        for arg, n in (("--nx", self.n_x), ("--ny", self.n_y)):
            if not (isinstance(n, int) and 2 <= n <= 1000):
                raise StudyArgumentError(arg, f"must be an integer in [2, 1000], got {n!r}")
        for arg, r in (("--x-range", self.x_range), ("--y-range", self.y_range)):
            if r is not None and not (len(r) == 2 and all(map(_finite, r)) and r[0] < r[1]):
                raise StudyArgumentError(arg, f"must be two finite numbers LO < HI (pu), got {r!r}")
        for name in ATLAS_AXES:
            for arg, cond in ((f"--{name}", self.base), (f"--design-{name}", self.design)):
                if cond is not None and not _finite(getattr(cond, name)):
                    raise StudyArgumentError(arg, f"must be a finite number (pu), got "
                                             f"{getattr(cond, name)!r}")

    def _check_design(self) -> None:
        bad = [c for c in self.controllers if c not in KNOWN_CONTROLLERS]
        if bad or not self.controllers or len(set(self.controllers)) != len(self.controllers):
            raise StudyArgumentError("--controllers", "must be distinct names of "
                                     f"{', '.join(KNOWN_CONTROLLERS)}, got "
                                     f"{','.join(self.controllers) or 'nothing'}")
        if not (_finite(self.zeta) and 0 < self.zeta < 1):
            raise StudyArgumentError("--zeta", f"must lie in (0, 1), got {self.zeta!r}")
        if self.pss_signal not in ("omega", "Pe"):
            raise StudyArgumentError("--pss-signal", f"must be omega or Pe, got {self.pss_signal!r}")

    def _check_transient(self) -> None:
        f = self.fault
        if f.location not in FAULTS:
            raise StudyArgumentError("--fault", f"must be one of {', '.join(FAULTS)}, got {f.location!r}")
        if not (_finite(f.dt) and 0 < f.dt <= 0.01 and abs(CONTROLLER_TS / f.dt
                                                          - round(CONTROLLER_TS / f.dt)) < 1e-9):
            raise StudyArgumentError("--dt", f"must divide the controllers' sample period "
                                     f"{CONTROLLER_TS} s (0.01, 0.005, 0.0025, ...), got {f.dt!r}")
        if not (_finite(f.t) and 0 <= f.t):
            raise StudyArgumentError("--fault-t", f"must be a time >= 0 s, got {f.t!r}")
        if not (_finite(self.cct_tol) and 0 < self.cct_tol <= 0.1):
            raise StudyArgumentError("--cct-tol", f"must lie in (0, 0.1] s, got {self.cct_tol!r}")
        if not (_finite(self.cct_upper) and self.cct_tol < self.cct_upper <= 2.0):
            raise StudyArgumentError("--cct-upper", f"must lie in ({self.cct_tol:g}, 2] s, got "
                                     f"{self.cct_upper!r}")
        if not (_finite(f.cycles) and 0 < f.cycles <= self.cct_upper * self.params.f0):
            raise StudyArgumentError("--fault-cycles", f"must lie in (0, {self.cct_upper * self.params.f0:g}]"
                                     f" cycles (up to --cct-upper), got {f.cycles!r}")
        if not (_finite(f.t_end) and f.t + self.cct_upper < f.t_end <= 120):
            raise StudyArgumentError("--t-end", f"must lie in ({f.t + self.cct_upper:g}, 120] s (after "
                                     f"the longest fault clears), got {f.t_end!r}")

    def to_dict(self) -> dict:
        """Plain data (nested dicts, lists, numbers, strings, None)."""
        return json.loads(json.dumps(dataclasses.asdict(self)))

    def to_json(self) -> str:
        """Canonical JSON (sorted keys, no spaces)."""
        return json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":"))

    def digest(self) -> str:
        """SHA-256 of :meth:`to_json`, hex, first 16 digits."""
        return hashlib.sha256(self.to_json().encode()).hexdigest()[:16]

    @classmethod
    def from_dict(cls, d: dict) -> StudySpec:
        """Inverse of :meth:`to_dict`."""
        d = dict(d)
        d["base"] = OperatingConditions(**d["base"])
        d["design"] = OperatingConditions(**d["design"]) if d.get("design") else None
        d["fault"] = FaultSpec(**d["fault"])
        d["params"] = SystemParams(**d["params"])
        d["options"] = ModelOptions(**d["options"])
        d["controllers"] = tuple(d["controllers"])
        for k in ("x_range", "y_range"):
            d[k] = tuple(d[k]) if d.get(k) is not None else None
        return cls(**d)
