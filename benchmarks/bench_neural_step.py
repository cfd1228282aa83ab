"""Cost of one online learning step of the neural damping controller.

One step = identifier update from the plant-vs-identifier error, controller
update by back-propagation through the identifier, forward pass for the
output (plus guardrail checks and the learning-trace record). Budget: the 20 s
run (2000 samples at Ts = 0.01 s) with online learning in <= 1 s including
the plant simulation, i.e. <= ~300 µs per step.

Compared, on the same recorded closed-loop signals (``step`` replayed):

- ``autograd``: ``NeuralDampingController(backend="autograd")`` -- torch
  autograd graphs and ``torch.optim`` every sample;
- ``torch-manual``: the hand-written gradients of the fast path, but on torch
  tensors under ``torch.no_grad`` (this file; no guardrail, no history);
- ``numpy``: the default ``backend="numpy"`` -- the hand-written gradients on
  numpy views of the nn.Modules' parameter storage (guardrails and history
  included).

Also timed: a whole 20 s closed-loop run on the toy oscillator (plant +
controller), and the 20 s nonlinear heavy fault scenario of the model with the
pre-trained neural δ -> M2 controller learning online (the pre-training, a few
seconds, is not timed). Medians of several repeats, single torch thread (the
default torch thread count is reported too).

Run: ``.venv/bin/python benchmarks/bench_neural_step.py [--repeats 7] [--json out.json]``
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import sys
import time

import numpy as np
import torch

from owpp_model.controllers.neural import NeuralDampingController, difference_basis
from owpp_model.testing.toy_plant import ToyOscillator

N_STEPS = 2000


class TorchManualStep:
    """The fast path's algorithm (SGD) written with torch tensor ops, no autograd."""

    def __init__(self, ctrl: NeuralDampingController) -> None:
        self.c = ctrl
        self.id_p = [p.detach() for p in (ctrl.identifier.W1, ctrl.identifier.b1,
                                          ctrl.identifier.W2, ctrl.identifier.b2)]
        self.co_p = [p.detach() for p in (ctrl.controller.W1, ctrl.controller.b1,
                                          ctrl.controller.W2, ctrl.controller.b2)]
        n, m = ctrl.identifier.n, ctrl.identifier.m
        n_y, n_u = ctrl.controller.n_y, ctrl.controller.n_u
        self.Tw = torch.from_numpy(difference_basis(n, ctrl.Ts, ctrl.f_mode))
        self.Ty = torch.from_numpy(difference_basis(n_y, ctrl.Ts, ctrl.f_mode))
        self.wh = torch.zeros(n, dtype=torch.float64)
        self.yh = torch.zeros(n_y, dtype=torch.float64)
        self.xid = torch.zeros(n + m, dtype=torch.float64)
        self.xco = torch.zeros(n_y + n_u, dtype=torch.float64)
        self.hid = torch.zeros(ctrl.identifier.hidden, dtype=torch.float64)
        self.yhat = 0.0
        self.k = 0

    @staticmethod
    def _backward_sgd(p: list[torch.Tensor], x: torch.Tensor, h: torch.Tensor, dz: float,
                      lr: float) -> None:
        W1, b1, W2, b2 = p
        da = (dz * W2[0]) * (1.0 - h * h)
        W2.sub_(lr * dz * h.unsqueeze(0))
        b2.sub_(lr * dz)
        W1.sub_(lr * torch.outer(da, x))
        b1.sub_(lr * da)

    def step(self, y: float, omega: float) -> float:
        c = self.c
        n, n_y = c.identifier.n, c.controller.n_y
        w, yn = omega / c.omega_scale, y / c.y_scale
        with torch.no_grad():
            if self.k > 0:
                self._backward_sgd(self.id_p, self.xid, self.hid, self.yhat - w, c.eta_id)
                self.wh[1:] = self.wh[:-1].clone()
                self.wh[0] = w
                self.yh[1:] = self.yh[:-1].clone()
                self.yh[0] = yn
                self.xid[n + 1:] = self.xid[n:-1].clone()
            else:
                self.wh[:] = w
                self.yh[:] = yn
            self.xid[:n] = self.Tw @ self.wh
            self.xco[:n_y] = self.Ty @ self.yh
            W1c, b1c, W2c, b2c = self.co_p
            W1, b1, W2, b2 = self.id_p
            hc = torch.tanh(W1c @ self.xco + b1c)
            h0 = torch.tanh(b1c)                   # the controller at rest (zero input)
            g = math.tanh(float(W2c[0] @ hc) + float(b2c[0]))
            g0 = math.tanh(float(W2c[0] @ h0) + float(b2c[0]))
            v = g - g0                             # its output minus its output at rest
            self.xid[n] = v
            h = torch.tanh(W1 @ self.xid + b1)
            z = float(W2[0] @ h) + float(b2[0]) + float(self.xid[0])
            gain = float(W2[0] @ ((1.0 - h * h) * W1[:, n]))
            dz0 = z * gain * (1.0 - g0 * g0)
            da0 = (dz0 * W2c[0]) * (1.0 - h0 * h0)  # the rest term's gradient, before the update
            self._backward_sgd(self.co_p, self.xco, hc, z * gain * (1.0 - g * g), c.eta_co)
            W2c.add_(c.eta_co * dz0 * h0.unsqueeze(0))
            b2c.add_(c.eta_co * dz0)
            b1c.add_(c.eta_co * da0)
            hc = torch.tanh(W1c @ self.xco + b1c)
            v = (math.tanh(float(W2c[0] @ hc) + float(b2c[0]))
                 - math.tanh(float(W2c[0] @ torch.tanh(b1c)) + float(b2c[0])))
            self.xid[n] = v
            self.hid = torch.tanh(W1 @ self.xid + b1)
            self.yhat = float(W2[0] @ self.hid) + float(b2[0]) + float(self.xid[0])
            if c.controller.n_u:
                self.xco[n_y + 1:] = self.xco[n_y:-1].clone()
                self.xco[n_y] = v
        self.k += 1
        return c.u_max * v


def _signals() -> tuple[np.ndarray, np.ndarray]:
    """Closed-loop (y, Δω) of the toy plant, replayed into each implementation."""
    plant = ToyOscillator()
    c = NeuralDampingController(seed=0, eta_id=0.05)
    r = plant.run(c, t_end=N_STEPS * plant.Ts, pulse=0.3)
    return r["delta"], r["omega"]


def _time_replay(make, ys: np.ndarray, ws: np.ndarray, repeats: int) -> list[float]:
    out = []
    for _ in range(repeats):
        stepper = make()
        step = stepper.step
        t0 = time.perf_counter()
        for y, w in zip(ys.tolist(), ws.tolist(), strict=True):
            step(y, w)
        out.append((time.perf_counter() - t0) / len(ys) * 1e6)
    return out


def _check_torch_manual_matches(ys: np.ndarray, ws: np.ndarray) -> float:
    """Largest |u| difference between torch-manual and the numpy path (sanity)."""
    a = NeuralDampingController(seed=0, learn_range=math.inf)
    b = TorchManualStep(NeuralDampingController(seed=0, learn_range=math.inf))
    d = 0.0
    for y, w in zip(ys[:300].tolist(), ws[:300].tolist(), strict=True):
        d = max(d, abs(a.step(y, w) - b.step(y, w)))
    return d


def main(argv: list[str] | None = None) -> dict[str, object]:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--json", default=None, help="write the figures to this file")
    args = ap.parse_args(argv)

    default_threads = torch.get_num_threads()
    torch.set_num_threads(1)
    ys, ws = _signals()
    check = _check_torch_manual_matches(ys, ws)
    if check > 1e-9:
        raise SystemExit(f"torch-manual disagrees with the numpy path by {check:g}")

    makers = {
        "autograd": lambda: NeuralDampingController(seed=0, backend="autograd"),
        "autograd-adam": lambda: NeuralDampingController(seed=0, backend="autograd",
                                                         optimizer="adam", eta_id=1e-3,
                                                         eta_co=1e-3),
        "torch-manual": lambda: TorchManualStep(NeuralDampingController(seed=0)),
        "numpy": lambda: NeuralDampingController(seed=0),
        "numpy-adam": lambda: NeuralDampingController(seed=0, optimizer="adam", eta_id=1e-3,
                                                      eta_co=1e-3),
    }
    res: dict[str, object] = {"steps": N_STEPS, "repeats": args.repeats,
                              "torch": torch.__version__, "cpu_count": os.cpu_count(),
                              "default_torch_threads": default_threads,
                              "loadavg_1min": os.getloadavg()[0]}
    per_step = {}
    for name, make in makers.items():
        reps = args.repeats if not name.startswith("autograd") else max(3, args.repeats // 2)
        t = _time_replay(make, ys, ws, reps)
        per_step[name] = {"median_us": statistics.median(t), "min_us": min(t)}
    res["per_step"] = per_step

    plant = ToyOscillator()
    runs, plant_only = [], []
    for _ in range(args.repeats):
        c = NeuralDampingController(seed=0)
        t0 = time.perf_counter()
        plant.run(c, t_end=N_STEPS * plant.Ts, pulse=0.3)
        runs.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        plant.run(None, t_end=N_STEPS * plant.Ts, pulse=0.3)
        plant_only.append(time.perf_counter() - t0)
    res["toy_20s_closed_loop_ms"] = statistics.median(runs) * 1e3
    res["toy_20s_plant_only_ms"] = statistics.median(plant_only) * 1e3

    # the real thing: 20 s nonlinear heavy fault scenario, neural δ -> M2 learning online
    import owpp_model as om
    from owpp_model.controllers.pretrain import pretrained_controller
    from owpp_model.simulation import scenarios as S

    params = om.SystemParams()
    op = om.solve_operating_point(params, om.HEAVY)
    sc = S.paper_nonlinear_heavy()
    ctrl = pretrained_controller(params, op, output="delta", input="M2", save=False)
    nl, nl_none, statuses = [], [], set()
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        r = om.simulate(op, sc, ctrl)
        nl.append(time.perf_counter() - t0)
        statuses.add((r.status, ctrl.status))
        t0 = time.perf_counter()
        om.simulate(op, sc)
        nl_none.append(time.perf_counter() - t0)
    res["model_20s_nonlinear_neural_ms"] = statistics.median(nl) * 1e3
    res["model_20s_nonlinear_none_ms"] = statistics.median(nl_none) * 1e3
    res["model_run_status"] = sorted(statuses)

    print(f"one online learning step ({N_STEPS} replayed samples, median of repeats; "
          f"load avg {res['loadavg_1min']:.2f}, {os.cpu_count()} cpus):")
    for name, v in per_step.items():
        print(f"  {name:14s} {v['median_us']:8.1f} µs/step   (min {v['min_us']:.1f})")
    base = per_step["autograd"]["median_us"]
    fast = per_step["numpy"]["median_us"]
    print(f"  speed-up numpy vs autograd: {base / fast:.1f}x; budget 300 µs/step "
          f"{'met' if fast <= 300 else 'NOT met'}")
    print(f"20 s toy run with online learning: {res['toy_20s_closed_loop_ms']:.1f} ms "
          f"(plant alone {res['toy_20s_plant_only_ms']:.1f} ms)")
    print(f"20 s nonlinear heavy fault run, neural δ->M2 learning online: "
          f"{res['model_20s_nonlinear_neural_ms']:.0f} ms (budget 1000 ms; without a controller "
          f"{res['model_20s_nonlinear_none_ms']:.0f} ms, which pole-slips and stops early); "
          f"status (simulation, controller) {res['model_run_status']}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(res, fh, indent=2)
    return res


if __name__ == "__main__":
    main(sys.argv[1:])
