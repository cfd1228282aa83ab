"""``owpp-study``: run an atlas study from the command line.

Examples::

    owpp-study                                   # 40 x 40 Pw x P small-signal map -> atlas.nc
    owpp-study --transient --nx 10 --ny 10 -o cct.nc
    owpp-study --scheduler tcp://10.0.0.5:8786 --transient

Exit status: 0 done, 2 bad arguments (one line naming the argument and its
valid range), 3 parts of another study in the way (use ``--fresh``), 130
interrupted (Ctrl-C; the same command resumes).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from ..atlas.grid import ATLAS_AXES, AtlasError
from ..atlas.small_signal import KNOWN_CONTROLLERS, SMALL_SIGNAL_CONTROLLERS
from ..atlas.transient import CCT_TOL_S, CCT_UPPER_S, FaultSpec
from ..model.dynamics import FAULTS
from ..model.params import HEAVY, LIGHT, OperatingConditions
from .runner import run_study
from .spec import StudyArgumentError, StudySpec
from .store import StudyResumeError, parts_dir

__all__ = ["main"]

PRESETS = {"light": LIGHT, "heavy": HEAVY}


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line error and exit status 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"owpp-study: {message}\n")


def _int_in(lo: int, hi: int):
    """An argparse type: an integer in [lo, hi], the range named in the error."""
    def parse(text: str) -> int:
        try:
            return int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be an integer in [{lo}, {hi}], got {text!r}") from None
    return parse


def _number(what: str):
    """An argparse type: a float, ``what`` (its unit and range) named in the error."""
    def parse(text: str) -> float:
        try:
            return float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be a number ({what}), got {text!r}") from None
    return parse


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog="owpp-study", description="Robustness atlas: every controller over a grid of "
                "operating points, locally or on a Dask cluster, into one netCDF file.")
    g = p.add_argument_group("grid")
    g.add_argument("--x", default="Pw", help=f"x axis, one of {', '.join(ATLAS_AXES)} (default Pw)")
    g.add_argument("--y", default="P", help="y axis (default P)")
    g.add_argument("--nx", type=_int_in(2, 1000), default=40, help="x values, 2..1000 (default 40)")
    g.add_argument("--ny", type=_int_in(2, 1000), default=40, help="y values, 2..1000 (default 40)")
    g.add_argument("--x-range", type=_number("pu, LO < HI"), nargs=2, metavar=("LO", "HI"),
                   help="x range, pu (default: the feasible interval at the base point)")
    g.add_argument("--y-range", type=_number("pu, LO < HI"), nargs=2, metavar=("LO", "HI"),
                   help="y range, pu")
    g.add_argument("--base", choices=sorted(PRESETS), default="light",
                   help="base operating point, Table 1 (default light)")
    for name in ATLAS_AXES:
        g.add_argument(f"--{name}", type=_number("pu"), help=f"base {name}, pu (overrides --base)")
    c = p.add_argument_group("controllers")
    c.add_argument("--controllers", default=",".join(SMALL_SIGNAL_CONTROLLERS),
                   help="comma-separated subset of " + ", ".join(KNOWN_CONTROLLERS)
                   + " (default: all but neural_frozen)")
    c.add_argument("--design", choices=["base", *sorted(PRESETS)], default="base",
                   help="where the fixed PSS and lead-lag are designed (default: the base point)")
    c.add_argument("--zeta", type=_number("in (0, 1)"), default=0.15, help="target damping ratio, (0, 1)")
    c.add_argument("--pss-signal", default="omega", help="PSS input signal, omega or Pe")
    t = p.add_argument_group("transient (off unless --transient)")
    t.add_argument("--transient", action="store_true",
                   help="also the fault metrics, the transient CCT (first and back swing) and the "
                        "post-fault zeta_min")
    t.add_argument("--fault", default="infinite_bus", help=f"fault location, one of {', '.join(FAULTS)}")
    t.add_argument("--fault-t", type=_number("s, >= 0"), default=1.0, help="fault inception, s")
    t.add_argument("--fault-cycles", type=_number("cycles, > 0"), default=7.0,
                   help="metrics-run fault duration, cycles")
    t.add_argument("--t-end", type=_number("s, <= 120"), default=10.0, help="simulated time, s")
    t.add_argument("--dt", type=_number("s, divides 0.01"), default=0.01,
                   help="integration step, s (divides 0.01)")
    t.add_argument("--cct-tol", type=_number("s, in (0, 0.1]"), default=CCT_TOL_S,
                   help="CCT tolerance, s, (0, 0.1]")
    t.add_argument("--cct-upper", type=_number("s, <= 2"), default=CCT_UPPER_S, help="CCT search bound, s")
    r = p.add_argument_group("running")
    r.add_argument("-o", "--output", default="atlas.nc", help="result file (default atlas.nc)")
    r.add_argument("--chunk", type=_int_in(1, 100_000), default=40,
                   help="cells per chunk, 1..100000 (default 40)")
    r.add_argument("--workers", type=_int_in(1, 1024), help="local processes (default: the machine's cores)")
    r.add_argument("--scheduler", help="Dask scheduler address, e.g. tcp://host:8786")
    r.add_argument("--fresh", action="store_true", help="discard chunks of an earlier run")
    r.add_argument("--keep-parts", action="store_true", help="keep the chunk directory")
    r.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


def spec_from_args(a: argparse.Namespace) -> StudySpec:
    """The study the parsed arguments describe (not yet checked)."""
    base = PRESETS[a.base]
    over = {k: getattr(a, k) for k in ATLAS_AXES if getattr(a, k) is not None}
    base = OperatingConditions(**{**vars(base), **over})
    design = None if a.design == "base" else PRESETS[a.design]
    return StudySpec(x=a.x, y=a.y, n_x=a.nx, n_y=a.ny,
                     x_range=tuple(a.x_range) if a.x_range else None,
                     y_range=tuple(a.y_range) if a.y_range else None, base=base, design=design,
                     controllers=tuple(s.strip() for s in a.controllers.split(",") if s.strip()),
                     zeta=a.zeta, pss_signal=a.pss_signal, transient=a.transient,
                     fault=FaultSpec(a.fault, a.fault_t, a.fault_cycles, a.t_end, a.dt),
                     cct_tol=a.cct_tol, cct_upper=a.cct_upper, chunk_cells=a.chunk)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit status."""
    parser = _parser()
    a = parser.parse_args(argv)
    try:
        spec = spec_from_args(a).check()
        run = run_study(spec, a.output, scheduler=a.scheduler, workers=a.workers, fresh=a.fresh,
                        keep_parts=a.keep_parts, progress=not a.no_progress)
    except (StudyArgumentError, AtlasError) as exc:
        print(f"owpp-study: {exc}", file=sys.stderr)
        return 2
    except StudyResumeError as exc:
        print(f"owpp-study: {exc}", file=sys.stderr)
        return 3
    except KeyboardInterrupt:
        print(f"owpp-study: interrupted; the finished chunks are kept in {parts_dir(Path(a.output))}, "
              "run the same command again to resume", file=sys.stderr)
        return 130
    print(f"wrote {run.path} ({run.n_chunks} chunks: {run.computed} computed, {run.skipped} resumed)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
