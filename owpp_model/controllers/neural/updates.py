"""The update rules of one online sample: the numpy fast path and the torch-autograd reference.

Every sample (the post-control phase of the paper) a rule

1. updates the identifier from ``e_id = ½ (Δω(k) − Δω̂(k))²``, where ``Δω̂(k)``
   is the prediction the identifier made at the previous sample (with the
   input that was *applied* then, see
   :meth:`~owpp_model.controllers.neural.adaptive.NeuralDampingController.applied`);
2. updates the controller by back-propagating
   ``e_co = ½ (ω_ref − Δω̂(k+1))² + ½ ρ (u/u_scale)²``, ``ω_ref = 0``, through the
   identifier (whose weights are frozen in that backward pass) into the
   controller, straight through the output limit;
3. recomputes the controller output with the new weights.

The controller's output is its network's output minus the network's output at
zero input, both with the present weights (:class:`~.networks.NeuralController`),
so it is zero at rest whatever the weights; step 2 back-propagates through
that difference and step 3 recomputes both terms.

With a measurement delay of ``n`` samples, step 2 is done for the output of
sample ``j = k - n``, the received measurement's time stamp (the identifier's
regressor then holds the inputs of ``j``; :mod:`.adaptive`).

Learning is plain gradient descent (the paper's delta rule) or Adam. The
gradient is truncated at the recurrent inputs: the controller's past outputs
are treated as given inputs, as in the paper's delta rule (no
back-propagation through time). :class:`NumpyRule` and :class:`AutogradRule`
compute the same thing; the tests check that whole runs agree to round-off.
"""

from __future__ import annotations

import math
from typing import Any

import torch

from owpp_model.controllers.neural.fastpath import FastAdam, FastSGD
from owpp_model.controllers.neural.guardrails import within

__all__ = ["AutogradRule", "NumpyRule", "StepResult"]

#: ``(a, err, yhat², gain)``: normalised output, normalised identifier error,
#: normalised squared prediction, ∂ŷ/∂a (NaN if not computed).
StepResult = tuple[float, float, float, float]


class NumpyRule:
    """The hand-written gradients on the modules' storage (``backend="numpy"``)."""

    def __init__(self, c: Any) -> None:  # c: the NeuralDampingController (adaptive.py) it updates
        self.c = c
        make = FastSGD if c.optimizer == "sgd" else FastAdam
        self.opt_id = make(c._fid, c.eta_id)
        self.opt_co = make(c._fco, c.eta_co)

    def learn(self, k: int, w: float, yn: float) -> StepResult:
        """One sample: identifier update, controller update, output (normalised)."""
        c = self.c
        fid, fco = c._fid, c._fco
        # 1. identifier, from the prediction made at k-1 (weights unchanged since)
        err = c._yhat - w if k >= 1 else 0.0
        R = c.learn_range
        if k >= 1 and c.adapt_identifier and abs(w) <= R and within(c._xid, R):
            fid.backward(c._xid, c._hid, err)
            self.opt_id.step()
        c._shift_in(k, w, yn)
        xi = c._excite(k)
        xco_j, xi_j, on_j = c._at_stamp(k, xi)
        c._inrange = within(c._xid, R) and within(xco_j, R)
        n = c.identifier.n
        on = k >= c.warmup
        acting = c.act and on
        v = 0.0
        gain = math.nan
        if on and (c.act or c.adapt_controller):
            zc, hc = fco.forward(c._xco)
            z0, h0 = fco.rest()
            g, g0 = math.tanh(zc), math.tanh(z0)
            v = g - g0                      # the output minus the output at rest
            if c.adapt_controller and c._inrange and on_j:
                # 2. controller through the frozen identifier; straight-through
                # gradient at the output limit. With a delay, the output of sample
                # j = k - n_delay (the measurement's time stamp), recomputed at x_co(j)
                if c.n_delay:
                    zj, hj = fco.forward(xco_j)
                    gj = math.tanh(zj)
                    vj = gj - g0
                else:
                    hj, gj, vj = hc, g, v
                a_j = c._xid[n]
                slot = min(c._hi, max(c._lo, vj + xi_j)) if c.act else vj
                c._xid[n] = slot
                z, h = fid.forward(c._xid)
                if c.identifier.residual:
                    z += c._xid[0]
                gain = fid.dz_dx(h, n)
                dv = z * gain + c.effort * vj
                fco.backward(xco_j, hj, dv * (1.0 - gj * gj))
                fco.subtract_rest(h0, dv * (1.0 - g0 * g0))
                self.opt_co.step()
                c._xid[n] = a_j             # the applied a(j) (with no delay _finish sets a(k))
                zc, _ = fco.forward(c._xco)
                z0, _ = fco.rest()          # the rest output of the new weights
                v = math.tanh(zc) - math.tanh(z0)
        a = c._finish(v, xi, acting)
        if not math.isfinite(gain):
            gain = fid.dz_dx(c._hid, n)
        return a, err, c._yhat * c._yhat, gain


class AutogradRule:
    """The same algorithm with torch autograd and ``torch.optim`` (``backend="autograd"``)."""

    def __init__(self, c: Any) -> None:  # c: the NeuralDampingController (adaptive.py) it updates
        self.c = c
        make = torch.optim.SGD if c.optimizer == "sgd" else torch.optim.Adam
        self.opt_id = make(c.identifier.parameters(), lr=c.eta_id)
        self.opt_co = make(c.controller.parameters(), lr=c.eta_co)

    def _identifier(self, k: int, w: float) -> float:
        """Step 1; returns the normalised identifier error."""
        c = self.c
        if k < 1:
            return 0.0
        R = c.learn_range
        if not (c.adapt_identifier and abs(w) <= R and within(c._xid, R)):
            return c._yhat - w
        yhat = c.identifier(torch.from_numpy(c._xid.copy()))
        err = yhat.item() - w
        loss = 0.5 * (yhat - w) ** 2
        self.opt_id.zero_grad()
        loss.backward(inputs=list(c.identifier.parameters()))
        self.opt_id.step()
        return err

    def _controller(self, xco: torch.Tensor, xi: float, acting: bool) -> float:
        """Step 2 on the controller input ``xco`` (of the measurement's time stamp); returns
        the identifier's sensitivity ∂ŷ/∂a (NaN if ŷ = 0)."""
        c = self.c
        n = c.identifier.n
        vt = c.controller(xco)
        if acting:
            slot = vt + (torch.clamp(vt + xi, c._lo, c._hi) - vt).detach()
        else:
            slot = vt
        xid = torch.from_numpy(c._xid.copy())
        x = torch.cat([xid[:n], slot.reshape(1), xid[n + 1:]])
        x.retain_grad()
        z = c.identifier(x)
        loss = 0.5 * z**2 + 0.5 * c.effort * vt**2
        self.opt_co.zero_grad()
        loss.backward(inputs=[*c.controller.parameters(), x])
        self.opt_co.step()
        zf = z.item()
        return x.grad[n].item() / zf if zf != 0.0 else math.nan

    def learn(self, k: int, w: float, yn: float) -> StepResult:
        """One sample: identifier update, controller update, output (normalised)."""
        c = self.c
        err = self._identifier(k, w)
        c._shift_in(k, w, yn)
        R = c.learn_range
        xi = c._excite(k)
        xco_j, xi_j, on_j = c._at_stamp(k, xi)
        c._inrange = within(c._xid, R) and within(xco_j, R)
        on = k >= c.warmup
        acting = c.act and on
        v = 0.0
        gain = math.nan
        if on and (c.act or c.adapt_controller):
            xco = torch.from_numpy(c._xco.copy())
            if c.adapt_controller and c._inrange and on_j:
                gain = self._controller(torch.from_numpy(xco_j.copy()), xi_j, c.act)
            with torch.no_grad():
                v = float(c.controller(xco))
        a = c._finish(v, xi, acting)
        if not math.isfinite(gain):
            gain = c._fid.dz_dx(c._hid, c.identifier.n)
        return a, err, c._yhat * c._yhat, gain
