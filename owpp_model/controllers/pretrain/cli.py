"""``owpp-pretrain``: pre-train the neural controller and store the weights."""

from __future__ import annotations

import argparse
import functools
import importlib
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

from owpp_model.controllers.pretrain.cache import default_weights_path
from owpp_model.controllers.pretrain.phase import pretrain, summary
from owpp_model.controllers.pretrain.problems import PretrainProblem, model_problem
from owpp_model.controllers.pretrain.weights import save_weights

__all__ = ["main"]


def _load_factory(spec: str, condition: str) -> Callable[..., PretrainProblem]:
    if spec == "toy":  # the reference plant of the tests (a test oracle, not a model)
        from owpp_model.testing.toy_plant import toy_problem

        return toy_problem
    if spec == "model":
        return functools.partial(model_problem, condition=condition)
    mod, sep, name = spec.partition(":")
    if not sep:
        raise SystemExit(f"--plant must be 'model', 'toy' or 'module:function', got {spec!r}")
    return getattr(importlib.import_module(mod), name)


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
    ap = argparse.ArgumentParser(prog="owpp-pretrain", description=main.__doc__.splitlines()[0])
    ap.add_argument("--plant", default="model",
                    help="'model' (owpp_model linearised at --condition, the default), 'toy', "
                         "or 'module:function' returning a PretrainProblem")
    ap.add_argument("--condition", choices=("heavy", "light"), default="heavy",
                    help="Table 1 condition for --plant model")
    ap.add_argument("--input", default="M2")
    ap.add_argument("--output", default="delta")
    ap.add_argument("--u-max", type=float, default=0.1)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--optimizer", choices=("sgd", "adam"), default="sgd")
    ap.add_argument("--eta-id", type=float, default=0.005)
    ap.add_argument("--eta-co", type=float, default=0.05)
    ap.add_argument("--n-cascade", type=int, default=4)
    ap.add_argument("--out", type=Path, default=None,
                    help="weights file (default: neural_<key>.pt in the per-user cache, "
                         "$OWPP_CACHE_DIR or $XDG_CACHE_HOME/owpp-dash or ~/.cache/owpp-dash, "
                         "under weights/)")
    args = ap.parse_args(argv)
    factory = problem_factory if problem_factory is not None else _load_factory(
        args.plant, args.condition)
    problem = factory(input=args.input, output=args.output, u_max=args.u_max)
    res = pretrain(problem, seed=args.seed, n_cascade=args.n_cascade, optimizer=args.optimizer,
                   eta_id=args.eta_id, eta_co=args.eta_co)
    fit, cfit = res.identifier_fit, res.controller_fit
    path = args.out if args.out is not None else default_weights_path(res.key)
    save_weights(path, res.controller, key=res.key, params=res.key_params, meta=summary(res))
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
