"""``owpp-pretrain``: pre-train the neural controller and store the weights.

Arguments are checked before anything is computed or written: a pair the
model does not have or that cannot act on the EM mode, ``--n-cascade`` < 1,
a ``--Td`` that is negative or not a whole number of samples,
and ``--u-max``, ``--eta-id``, ``--eta-co`` that are not finite and > 0 end
with exit status 2 and one line naming the argument and its valid range
(:class:`ArgumentRangeError`); a weights file that cannot be written ends
with exit status 1 and one line. No traceback in either case.
"""

from __future__ import annotations

import argparse
import functools
import importlib
import math
import os
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

from owpp_model.controllers.pretrain.cache import default_weights_path
from owpp_model.controllers.pretrain.phase import pretrain, summary
from owpp_model.controllers.pretrain.problems import PretrainProblem, model_problem
from owpp_model.controllers.pretrain.weights import save_weights

__all__ = ["ArgumentRangeError", "check_args", "check_delay", "check_model_pair", "main"]

PROG = "owpp-pretrain"


class ArgumentRangeError(ValueError):
    """A command-line argument outside its valid range (the message names both)."""


def _positive(name: str, value: float) -> None:
    if not (math.isfinite(value) and value > 0.0):
        raise ArgumentRangeError(f"argument {name}: must be a finite number > 0, got {value!r}")


def check_args(args: argparse.Namespace) -> None:
    """The numeric arguments' ranges; raises :class:`ArgumentRangeError`."""
    if args.n_cascade < 1:
        raise ArgumentRangeError(f"argument --n-cascade: must be an integer >= 1 (learning "
                                 f"episodes in cascade), got {args.n_cascade}")
    for name in ("u_max", "eta_id", "eta_co"):
        _positive("--" + name.replace("_", "-"), getattr(args, name))


def check_delay(Td: float | None, Ts: float) -> None:
    """``--Td`` (s) against the problem's sample period; raises :class:`ArgumentRangeError`."""
    from owpp_model.controllers.sampled_loop import DelayError, delay_samples

    if Td is not None:
        try:
            delay_samples(Td, Ts)
        except DelayError as exc:
            raise ArgumentRangeError(f"argument --Td: {exc}") from exc


def check_model_pair(input: str, output: str, condition: str) -> None:  # noqa: A002 - the model's word
    """Check the pair on the model linearised at a Table 1 condition.

    Raises
    ------
    ArgumentRangeError
        If the model has no such control input or output, or the pair's
        residue at the EM mode is zero (it cannot act).
    """
    from owpp_model.controllers.lead_lag.controller import PairCannotActError, em_residue
    from owpp_model.model.equilibrium import solve_operating_point
    from owpp_model.model.linear import linearize
    from owpp_model.model.params import HEAVY, LIGHT, SystemParams
    from owpp_model.model.variables import CONTROL_INPUTS

    params = SystemParams()
    lin = linearize(solve_operating_point(params, {"heavy": HEAVY, "light": LIGHT}[condition]))
    inputs = [i for i in CONTROL_INPUTS if i in lin.inputs]
    if input not in inputs:
        raise ArgumentRangeError(f"argument --input: {input!r} is not a control input of the "
                                 f"model; one of {', '.join(inputs)}")
    if output not in lin.outputs:
        raise ArgumentRangeError(f"argument --output: {output!r} is not an output of the "
                                 f"model; one of {', '.join(lin.outputs)}")
    try:
        em_residue(lin, input, output)
    except PairCannotActError as exc:
        acting = [i for i in inputs if _acts(lin, i, output)]
        raise ArgumentRangeError(
            f"argument --input: {input} -> {output} cannot act on the EM mode at the "
            f"{condition} condition (zero residue); inputs that can: {', '.join(acting)}") from exc


def _acts(lin: object, input: str, output: str) -> bool:  # noqa: A002 - the model's word
    from owpp_model.controllers.lead_lag.controller import em_residue
    try:
        em_residue(lin, input, output)  # type: ignore[arg-type]
    except ValueError:
        return False
    return True


def _check_out(path: Path) -> None:
    """Raise OSError if ``path``'s directory cannot be made (an ancestor is a file, say)."""
    for parent in (path.parent, *path.parent.parents):
        if parent.exists():
            if not parent.is_dir():
                raise NotADirectoryError(20, "not a directory", str(parent))
            if not os.access(parent, os.W_OK):
                raise PermissionError(13, "permission denied", str(parent))
            return


def _fail(message: str, status: int) -> int:
    """Print ``message`` as one line on stderr; return ``status``."""
    print(f"{PROG}: error: {' '.join(message.split())}", file=sys.stderr)
    return status


def _load_factory(spec: str, condition: str) -> Callable[..., PretrainProblem]:
    if spec == "toy":  # the reference plant of the tests (a test oracle, not a model)
        from owpp_model.testing.toy_plant import toy_problem

        return toy_problem
    if spec == "model":
        return functools.partial(model_problem, condition=condition)
    mod, sep, name = spec.partition(":")
    if not sep:
        raise ArgumentRangeError(f"argument --plant: must be 'model', 'toy' or "
                                 f"'module:function', got {spec!r}")
    try:
        return getattr(importlib.import_module(mod), name)
    except (ImportError, AttributeError) as exc:
        raise ArgumentRangeError(f"argument --plant: cannot load {spec!r} ({exc})") from exc


def main(argv: Sequence[str] | None = None, *,
         problem_factory: Callable[..., PretrainProblem] | None = None) -> int:
    """``owpp-pretrain``: pre-train the neural controller and cache the weights.

    Parameters
    ----------
    argv : sequence of str, optional
        Command-line arguments (default ``sys.argv[1:]``).
    problem_factory : callable, optional
        ``factory(input=..., output=..., u_max=...) -> PretrainProblem``; if
        given, ``--plant`` and ``--condition`` are ignored. Without it
        ``--plant model`` (the default) pre-trains on ``owpp_model`` linearised
        at the Table 1 ``--condition``, with the key and cache path
        :func:`pretrained_controller` uses for the same plant.

    Returns
    -------
    int
        Exit status (0 on success).
    """
    ap = argparse.ArgumentParser(prog=PROG, description=main.__doc__.splitlines()[0])
    ap.add_argument("--plant", default="model",
                    help="'model' (owpp_model linearised at --condition, the default), 'toy', "
                         "or 'module:function' returning a PretrainProblem")
    ap.add_argument("--condition", choices=("heavy", "light"), default="heavy",
                    help="Table 1 condition for --plant model")
    ap.add_argument("--input", default="M2",
                    help="control input (a model input whose residue at the EM mode is not zero)")
    ap.add_argument("--output", default="delta", help="measured output of the model")
    ap.add_argument("--u-max", type=float, default=0.1,
                    help="output limit of the controller, input unit (finite, > 0)")
    ap.add_argument("--Td", type=float, default=None,
                    help="measurement delay of the controller, s (a whole number of samples "
                         "of the plant's Ts, 10 ms for the model, >= 0); default the pair's: 0 "
                         "for a signal measured at the actuator, 0.02 otherwise (delta or Vt "
                         "for M2)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--optimizer", choices=("sgd", "adam"), default="sgd")
    ap.add_argument("--eta-id", type=float, default=0.005,
                    help="identifier learning rate (finite, > 0)")
    ap.add_argument("--eta-co", type=float, default=0.05,
                    help="controller learning rate (finite, > 0)")
    ap.add_argument("--n-cascade", type=int, default=4,
                    help="learning episodes in cascade (>= 1)")
    ap.add_argument("--out", type=Path, default=None,
                    help="weights file (default: neural_<key>.pt in the per-user cache, "
                         "$OWPP_CACHE_DIR or $XDG_CACHE_HOME/owpp-dash or ~/.cache/owpp-dash, "
                         "under weights/)")
    args = ap.parse_args(argv)
    try:
        check_args(args)
        if problem_factory is None and args.plant == "model":
            check_model_pair(args.input, args.output, args.condition)
        factory = problem_factory if problem_factory is not None else _load_factory(
            args.plant, args.condition)
        problem = factory(input=args.input, output=args.output, u_max=args.u_max)
        check_delay(args.Td, problem.Ts)
    except ValueError as exc:             # named errors: the arguments do not fit the plant
        return _fail(str(exc), 2)
    try:
        if args.out is not None:
            _check_out(args.out)          # before minutes of training, not after
        delay = {} if args.Td is None else {"Td": args.Td}   # else the problem's default
        res = pretrain(problem, seed=args.seed, n_cascade=args.n_cascade,
                       optimizer=args.optimizer, eta_id=args.eta_id, eta_co=args.eta_co, **delay)
    except ValueError as exc:
        return _fail(f"cannot pre-train with these arguments: {exc}", 2)
    except OSError as exc:
        return _fail(f"cannot write the weights to {args.out}: {exc.strerror or exc} "
                     f"({exc.filename or args.out})", 1)
    fit, cfit = res.identifier_fit, res.controller_fit
    path = args.out if args.out is not None else default_weights_path(res.key)
    try:
        save_weights(path, res.controller, key=res.key, params=res.key_params, meta=summary(res))
    except OSError as exc:
        return _fail(f"cannot write the weights to {path}: {exc.strerror or exc} "
                     f"({exc.filename or path})", 1)
    print(f"{problem.output} -> {problem.input}: identifier validation loss "
          f"{fit.untrained_val_loss:.3g} -> {fit.best_val_loss:.3g} "
          f"(persistence predictor {fit.persistence_val_loss:.3g})")
    print("cascade ITAE per episode: " + ", ".join(f"{v:.4g}" for v in cfit.cascade_itae))
    for f in cfit.faults:
        print(f"guardrail: {f}")
    print(f"key {res.key}\nweights written to {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
