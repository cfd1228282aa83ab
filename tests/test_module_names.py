"""Issue 22: no function shadows a module, and no module only re-exports.

The rule (``owpp_model/__init__.py``'s docstring): a package never binds a name over one
of its own submodules, so ``import owpp_model.<pkg>.<module>`` always gives the module
and ``getattr(package, name)`` never changes with the import order. The functions the
README calls at the top level (``om.sweep``, ``om.simulate``, ``om.best_pair``) are
defined in modules of other names or in subpackages (``owpp_model.analysis.sweep``,
``owpp_model.simulation.nonlinear``, ``owpp_model.controllers.best_pair``).
"""

from __future__ import annotations

import ast
import importlib
import pkgutil
import sys
import types
from pathlib import Path

import pytest

import owpp_dash
import owpp_model

ROOT = Path(__file__).resolve().parents[1]


def _packages() -> list[types.ModuleType]:
    """Every package of owpp_model and owpp_dash, with all their submodules imported."""
    found = []
    for top in (owpp_model, owpp_dash):
        for info in pkgutil.walk_packages(top.__path__, top.__name__ + "."):
            if not info.name.endswith("__main__"):
                importlib.import_module(info.name)
        found += [m for name, m in list(sys.modules.items())
                  if name.split(".")[0] == top.__name__ and hasattr(m, "__path__")]
    return found


def test_no_package_binds_a_name_over_one_of_its_submodules():
    shadowed = []
    for pkg in _packages():
        for info in pkgutil.iter_modules(pkg.__path__):
            if info.name == "__main__":                  # run by ``python -m``, never imported
                continue
            bound = getattr(pkg, info.name, None)
            if not isinstance(bound, types.ModuleType):
                shadowed.append(f"{pkg.__name__}.{info.name} is a {type(bound).__name__}")
    assert shadowed == []


@pytest.mark.parametrize(("name", "module"), [
    ("sweep", "owpp_model.analysis.sweep"),
    ("simulate", "owpp_model.simulation.nonlinear"),
    ("best_pair", "owpp_model.controllers.best_pair"),
])
def test_the_readme_top_level_functions_stay_functions_and_their_modules_import(name, module):
    f = getattr(owpp_model, name)
    assert isinstance(f, types.FunctionType) and f.__module__ == module
    mod = importlib.import_module(module)
    assert isinstance(mod, types.ModuleType) and getattr(mod, name) is f
    # no module of the function's name in the package (checked on the files: an editable
    # install of another checkout could otherwise answer the import)
    for d in map(Path, owpp_model.__path__):
        assert not (d / f"{name}.py").exists() and not (d / name).is_dir()


@pytest.mark.parametrize("path", ["owpp_model/simulate.py", "owpp_model/simulation/__init__.py",
                                  "owpp_dash/pipeline/__init__.py"])
def test_the_removed_facades_stay_removed(path):
    """simulate.py is gone; the two package inits are docstrings that import nothing."""
    file = ROOT / path
    if path.endswith("simulate.py"):
        assert not file.exists()
        return
    body = ast.parse(file.read_text()).body
    assert len(body) == 1 and isinstance(body[0], ast.Expr), f"{path} should be a docstring only"
