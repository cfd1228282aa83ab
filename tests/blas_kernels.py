"""The BLAS kernels the tests run with: the ones the documented numbers were computed with.

OpenBLAS picks its kernels by CPU at load time, and kernels round differently.
Most results agree to 1e-12 whatever the kernels; a few documented ones do not:
the Nelder-Mead lead-lag optimiser (``tune_lead_lag``) follows another path
from a last-bit difference and lands in another local optimum (see
``docs/reproduction.md``, "Reproducibility across CPUs"). The numbers in
``docs/control.md`` and ``docs/reproduction.md`` were computed with OpenBLAS'
``SkylakeX`` (AVX-512) kernels; the test session asks for those before numpy
loads (``OPENBLAS_CORETYPE``), where the CPU has AVX-512.
"""

from __future__ import annotations

import ctypes
import glob
import os
import sys
from pathlib import Path

REFERENCE_CORE = "SkylakeX"
"""OpenBLAS core type of the documented numbers."""


def cpu_has_avx512() -> bool:
    """True if /proc/cpuinfo lists ``avx512f`` (Linux)."""
    try:
        return " avx512f" in Path("/proc/cpuinfo").read_text()
    except OSError:
        return False


INHERITED = os.environ.get("OPENBLAS_CORETYPE")
"""``OPENBLAS_CORETYPE`` as the test session found it (machines here set ``Haswell``)."""


def request_reference_kernels() -> str | None:
    """Ask for :data:`REFERENCE_CORE` before numpy loads, where the CPU has AVX-512.

    Overrides an inherited ``OPENBLAS_CORETYPE`` (the header names it):
    the suite checks the documented numbers, which need the reference kernels.
    ``OWPP_KEEP_BLAS_CORE=1`` keeps the inherited one (to see what changes).
    Returns the core asked for, or None.
    """
    if os.environ.get("OWPP_KEEP_BLAS_CORE") == "1":
        return INHERITED
    if "numpy" in sys.modules or not cpu_has_avx512():
        return None
    os.environ["OPENBLAS_CORETYPE"] = REFERENCE_CORE
    return REFERENCE_CORE


def numpy_core() -> str:
    """The core type numpy's OpenBLAS runs with, e.g. ``"SkylakeX"`` or ``"Zen"``."""
    import numpy as np

    libs = glob.glob(os.path.join(os.path.dirname(np.__file__) + ".libs", "libscipy_openblas*.so"))
    if not libs:
        return "unknown (no bundled OpenBLAS)"
    lib = ctypes.CDLL(libs[0])
    fn = lib.scipy_openblas_get_corename64_
    fn.restype = ctypes.c_char_p
    return fn().decode()


def header() -> str:
    """The pytest header line: the kernels in use and whether they are the reference."""
    core = numpy_core()
    was = f"; OPENBLAS_CORETYPE was {INHERITED}" if INHERITED not in (None, core) else ""
    if core.lower() == REFERENCE_CORE.lower():
        return f"OpenBLAS kernels: {core} (the documented numbers' reference{was})"
    return (f"OpenBLAS kernels: {core}, NOT the documented numbers' {REFERENCE_CORE} "
            f"(this CPU {'has' if cpu_has_avx512() else 'lacks'} AVX-512): the optimised "
            "lead-lag figures of docs/control.md and docs/reproduction.md may differ")
