"""The learning-trace logger of the online loop: one row per sample, no allocation per step."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["HISTORY_SCALARS", "LearningTrace"]

#: Scalar columns of the trace, in storage order (see :meth:`LearningTrace.history`).
HISTORY_SCALARS = ("t", "y", "omega", "u", "omega_hat", "e_id", "e_co", "id_gain", "in_range",
                   "u_applied")
_COL = {name: i for i, name in enumerate(HISTORY_SCALARS)}


class LearningTrace:
    """Preallocated buffer of the per-sample learning figures, doubled when full.

    Parameters
    ----------
    id_hidden, co_hidden : int
        Hidden sizes of the identifier and controller (their output-layer
        weights are logged every sample).
    capacity : int
        Initial number of rows.
    """

    def __init__(self, id_hidden: int, co_hidden: int, capacity: int = 2048) -> None:
        self.id_hidden, self.co_hidden = int(id_hidden), int(co_hidden)
        self._buf = np.full((0, len(HISTORY_SCALARS) + id_hidden + co_hidden), math.nan)
        self._grow(max(1, int(capacity)))

    def _grow(self, cap: int) -> None:
        old = self._buf
        buf = np.full((cap, old.shape[1]), math.nan)
        buf[:old.shape[0]] = old
        self._buf = buf

    def record(self, k: int, scalars: tuple[float, ...], id_w_out: np.ndarray,
               co_w_out: np.ndarray) -> None:
        """Write row ``k``: the first nine :data:`HISTORY_SCALARS` and the output weights.

        ``u_applied`` starts equal to ``u`` (the commanded value) until
        :meth:`set` overwrites it.
        """
        if k >= self._buf.shape[0]:
            self._grow(2 * self._buf.shape[0])
        row = self._buf[k]
        ns = len(HISTORY_SCALARS)
        row[:ns - 1] = scalars
        row[ns - 1] = scalars[3]
        row[ns:ns + self.id_hidden] = id_w_out
        row[ns + self.id_hidden:] = co_w_out

    def set(self, k: int, name: str, value: float) -> None:
        """Overwrite one scalar of row ``k`` (e.g. ``u_applied``)."""
        self._buf[k, _COL[name]] = value

    def history(self, K: int) -> dict[str, np.ndarray]:
        """Copies of the first ``K`` rows by name.

        Keys (all shape (K,) unless noted, K = samples so far):

        - ``t`` -- sample time k·Ts in s;
        - ``y``, ``omega`` -- the inputs received (output unit, pu);
        - ``u`` -- the returned (commanded) increment (input unit);
        - ``u_applied`` -- the increment reported by ``NeuralDampingController.applied`` (the
          command where it was not called);
        - ``omega_hat`` -- the identifier's prediction of ``omega`` made one
          sample earlier (pu; NaN at k = 0);
        - ``e_id`` -- ``½ (Δω − Δω̂)²`` in pu² (NaN at k = 0 and after a fault);
        - ``e_co`` -- ``½ Δω̂(k+1)²`` in pu², the controller cost after its
          update (with the commanded input);
        - ``id_gain`` -- the identifier's one-step sensitivity ∂Δω̂(k+1)/∂u(k)
          in pu per input unit (what the controller's gradient relies on);
        - ``in_range`` -- 1 where the inputs were within ``learn_range`` (the
          networks could learn), 0 where learning was suspended or faulted;
        - ``id_w_out`` (K, hidden) -- identifier output-layer weights;
        - ``co_w_out`` (K, hidden) -- controller output-layer weights.
                """
        buf = self._buf[:K]
        out = {name: buf[:, i].copy() for i, name in enumerate(HISTORY_SCALARS)}
        ns, hi = len(HISTORY_SCALARS), self.id_hidden
        out["id_w_out"] = buf[:, ns:ns + hi].copy()
        out["co_w_out"] = buf[:, ns + hi:].copy()
        return out
