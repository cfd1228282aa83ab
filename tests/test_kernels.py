"""docs/reproduction.md, "Reproducibility across CPUs": what BLAS kernels change and what not.

Each kernel needs its own process (OpenBLAS picks it when numpy loads): the same
designs are computed in a subprocess per ``OPENBLAS_CORETYPE`` and compared.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest
from blas_kernels import cpu_has_avx512

SCRIPT = """
import json, owpp_model as om
from owpp_model.controllers.lead_lag.tuning import tune_lead_lag
op = om.solve_operating_point(om.SystemParams(), om.LIGHT); lin = om.linearize(op)
out = {}
for inp, o in [("M2", "delta"), ("M2", "Vt"), ("delta2", "Pe")]:
    c = tune_lead_lag(lin, inp, o, u_min=-0.1, u_max=0.1)
    r = om.design_lead_lag(lin, inp, o, 0.15, u_min=-0.1, u_max=0.1, optimise=False)
    out[o + "->" + inp] = [c.design["zeta_min"], c.K, r.design["zeta_min"], r.K]
print(json.dumps(out))
"""


def _designs(core: str) -> dict[str, list[float]]:
    env = {**os.environ, "OPENBLAS_CORETYPE": core}
    out = subprocess.run([sys.executable, "-c", SCRIPT], env=env, capture_output=True,
                         text=True, check=True, timeout=300)
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.mark.skipif(not cpu_has_avx512(), reason="the SkylakeX kernels need AVX-512")
def test_residue_designs_agree_and_the_optimiser_follows_the_kernels() -> None:
    a, b = _designs("SkylakeX"), _designs("Haswell")
    for pair in a:
        assert a[pair][2:] == pytest.approx(b[pair][2:], rel=1e-9, abs=1e-12)   # residue designs
    # the optimiser lands elsewhere for at least one of the pairs (docs/control.md has the spread)
    assert max(abs(a[p][0] - b[p][0]) for p in a) > 1e-3
