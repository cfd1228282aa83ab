"""Fixtures shared by the model tests: the two Table 1 operating points, solved and linearised.

Module-scoped, as the test files had them; a file that needs another meaning of
``light``/``heavy`` defines its own fixture, which takes precedence.
"""

from __future__ import annotations

import blas_kernels  # first: it asks for the reference BLAS kernels before numpy loads
import pytest

blas_kernels.request_reference_kernels()

import owpp_model as om  # noqa: E402


def pytest_report_header() -> str:
    """Which BLAS kernels the numbers of this run come from."""
    return blas_kernels.header()


@pytest.fixture(scope="module")
def light() -> tuple[om.OperatingPoint, om.LinearModel]:
    """(operating point, linear model) at the paper's light condition, default options."""
    op = om.solve_operating_point(om.SystemParams(), om.LIGHT)
    return op, om.linearize(op)


@pytest.fixture(scope="module")
def heavy() -> tuple[om.OperatingPoint, om.LinearModel]:
    """(operating point, linear model) at the paper's heavy condition, default options."""
    op = om.solve_operating_point(om.SystemParams(), om.HEAVY)
    return op, om.linearize(op)
