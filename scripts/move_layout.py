"""Issue 22, step 1: move the modules of owpp_model/ and owpp_dash/ into packages by concept.

Run from the repository root on a clean checkout of main, then commit the result
alone (no other change in that commit)::

    PYTHONPATH=$PWD /work/main/.venv/bin/python scripts/move_layout.py
    git commit -m "Layout: move modules into packages by concept (scripts/move_layout.py, no logic change)"

What it does, in this order:

1. refuses to run on a dirty tree (``git status --porcelain`` must be empty), when a
   module of the table is missing, or when a module of the packages is in neither
   :data:`MOVES` nor :data:`STAYS` (a module added on main since the table was written:
   add it to the table first);
2. ``git mv`` of every entry of :data:`MOVES`, and a new ``__init__.py`` for each new
   package (:data:`NEW_PACKAGES`: a one-paragraph docstring, no re-exports);
3. rewrites every reference to a moved module in owpp_model/, owpp_dash/, tests/,
   benchmarks/, scripts/, examples/, docs/*.md, README.md and pyproject.toml:

   * import statements (read with :mod:`ast`): ``import a.b as c``, ``from a.b import x``,
     relative ``from ..b import x`` (re-computed from the module's *new* place, so a
     module that moves one level deeper gets one more dot), and ``from pkg import mod``
     where ``mod`` moved (split into ``from newpkg import newmod as mod``);
   * every other dotted name ``owpp_model.x.y`` / ``owpp_dash.x.y`` in code, strings
     (``monkeypatch`` / ``mock.patch`` targets, ``importlib.import_module``, logger
     names), comments and docstrings, ``python -m owpp_...``, console-script entry
     points; and file paths ``owpp_model/x.py``. A name that a package's ``__init__``
     binds to a function of the same name (``owpp_model.sweep``, ``owpp_model.best_pair``)
     is rewritten only where it is clearly the module: followed by ``.``, by a quote,
     after ``from`` / ``import`` / ``-m`` or in ``:mod:``;
4. the few non-import edits a move needs (:data:`EXTRA_EDITS`: paths computed from
   ``__file__``, a docstring that says which names shadow their modules); each must
   match exactly once, else the script stops and says which;
5. ``ruff check --select I --fix`` on the rewritten Python files (import blocks
   re-sorted and re-wrapped for the new names; nothing else), then ``git add``.

It does not commit. No module is merged or split and no code changes beyond import
paths and :data:`EXTRA_EDITS`. Façades (``owpp_model/simulate.py``,
``owpp_dash/pipeline.py``) move as they are; their removal is a later commit.
"""

from __future__ import annotations

import ast
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("owpp_model", "owpp_dash")

# old path -> (new path, why). Paths relative to the repository root.
MOVES: dict[str, tuple[str, str]] = {
    # ---- owpp_model/model: the system's equations and what they are written in ----
    "owpp_model/params.py": ("owpp_model/model/params.py",
                             "SystemParams, OperatingConditions: the model's data"),
    "owpp_model/options.py": ("owpp_model/model/options.py", "the model's structural options"),
    "owpp_model/param_checks.py": ("owpp_model/model/param_checks.py", "parameter errors and ranges"),
    "owpp_model/variables.py": ("owpp_model/model/variables.py",
                                "state, input and output names and positions"),
    "owpp_model/dynamics.py": ("owpp_model/model/dynamics.py",
                               "state and output equations, network solution"),
    "owpp_model/circuit.py": ("owpp_model/model/network_parts.py",
                              "renamed: 'circuit' did not say it holds the network parts both converter "
                              "models share (faulted bus, line flow, offshore side)"),
    "owpp_model/vector_control.py": ("owpp_model/model/vector_control.py",
                                     "the vector-controlled inverter model"),
    "owpp_model/equilibrium.py": ("owpp_model/model/equilibrium.py", "operating point / steady state"),
    "owpp_model/linear.py": ("owpp_model/model/linear.py", "linearisation A, B, C, D"),
    "owpp_model/actuators.py": ("owpp_model/model/actuators.py", "each input's physical range and headroom"),
    # ---- owpp_model/analysis: what is computed from the linear model ----
    "owpp_model/eigen.py": ("owpp_model/analysis/eigen.py",
                            "eigen kernel: modes, participation, PBH, residues"),
    "owpp_model/modal.py": ("owpp_model/analysis/modal.py", "ModalAnalysis"),
    "owpp_model/mode_shape.py": ("owpp_model/analysis/mode_shape.py",
                                 "mode shape and participation of one mode"),
    "owpp_model/selection.py": ("owpp_model/analysis/selection.py",
                                "input-output selection measures, ranking"),
    "owpp_model/sweep.py": ("owpp_model/analysis/sweep.py", "Fig. 3 sweep of the measures"),
    "owpp_model/sweep_ranges.py": ("owpp_model/analysis/sweep_ranges.py",
                                   "the sweep's ranges and their checks"),
    "owpp_model/control_loops.py": ("owpp_model/analysis/control_loops.py",
                                    "each vector-control loop's eigenvalue in the linear model"),
    "owpp_model/feasibility.py": ("owpp_model/analysis/feasibility.py",
                                  "where an operating point exists (a search over points, like the sweep)"),
    # ---- owpp_model/simulation: time domain ----
    "owpp_model/scenarios.py": ("owpp_model/simulation/scenarios.py", "the disturbances a simulation runs"),
    "owpp_model/metrics.py": ("owpp_model/simulation/metrics.py", "metrics of a time response"),
    # ---- owpp_model/controllers ----
    "owpp_model/controllers/lead_lag.py": ("owpp_model/controllers/lead_lag/controller.py",
                                           "lead-lag design was spread over three modules: one package"),
    "owpp_model/controllers/tuning.py": ("owpp_model/controllers/lead_lag/tuning.py", "lead-lag tuning"),
    "owpp_model/controllers/design.py": ("owpp_model/controllers/lead_lag/design.py",
                                         "the lead-lag design the library offers"),
    "owpp_model/best_pair.py": ("owpp_model/controllers/best_pair.py",
                                "the pair chosen by what a designed controller achieves on it"),
    # ---- owpp_model/atlas ----
    "owpp_model/atlas/maps.py": ("owpp_model/atlas/atlas_map.py",
                                 "renamed after what it returns (AtlasMap), as transient_map.py returns a "
                                 "TransientMap ('maps' beside 'small_signal' said neither)"),
    # ---- owpp_model/paper: the paper's studies and tables ----
    "owpp_model/comparison.py": ("owpp_model/paper/claim3.py",
                                 "renamed: the claim-3 study (so named in the report)"),
    "owpp_model/converter_models.py": ("owpp_model/paper/converter_table.py",
                                       "renamed: a comparison table, not converter models"),
    "owpp_model/atlas/verdict.py": ("owpp_model/paper/claim3_atlas.py",
                                    "claim 3 over the operating range, in tables: a paper study"),
    # ---- owpp_dash/server: the web server and its guards ----
    "owpp_dash/app.py": ("owpp_dash/server/app.py", "the viser application, one session per tab"),
    "owpp_dash/origin.py": ("owpp_dash/server/origin.py", "same-origin policy, no share tunnel"),
    "owpp_dash/client_input.py": ("owpp_dash/server/client_input.py", "what a browser may send"),
    "owpp_dash/served_client.py": ("owpp_dash/server/served_client.py", "the page the server serves"),
    "owpp_dash/client_cache.py": ("owpp_dash/server/client_cache.py", "the bounded cache of served clients"),
    "owpp_dash/warmup.py": ("owpp_dash/server/warmup.py", "work done once when the server starts"),
    # ---- owpp_dash/session: one browser's session, its state, jobs and workers ----
    "owpp_dash/browser_session.py": ("owpp_dash/session/session.py",
                                     "renamed: holds Session (session.py held SessionModel)"),
    "owpp_dash/session.py": ("owpp_dash/session/state.py",
                             "renamed: holds SessionModel, the session's plain state"),
    "owpp_dash/jobs.py": ("owpp_dash/session/jobs.py", "the session's jobs"),
    "owpp_dash/worker.py": ("owpp_dash/session/worker.py", "latest-wins worker thread"),
    "owpp_dash/pair_job.py": ("owpp_dash/session/pair_job.py", "the Best pair job"),
    # ---- owpp_dash/pipeline: control values -> owpp_model results ----
    "owpp_dash/pipeline.py": ("owpp_dash/pipeline/__init__.py",
                              "the pipeline facade becomes the package's __init__, as is (removed later)"),
    "owpp_dash/analysis.py": ("owpp_dash/pipeline/analysis.py", "small-signal side of the pipeline"),
    "owpp_dash/runs.py": ("owpp_dash/pipeline/runs.py", "time-domain side of the pipeline"),
    "owpp_dash/run_info.py": ("owpp_dash/pipeline/run_info.py", "what a run was, as plain dicts"),
    "owpp_dash/neural_weights.py": ("owpp_dash/pipeline/neural_weights.py",
                                    "a run's neural controller weights (runs.py needs them)"),
    # ---- owpp_dash/controls: the control panel and what it holds ----
    "owpp_dash/controls.py": ("owpp_dash/controls/panel.py", "the control panel: handles, builder, reads"),
    "owpp_dash/number_field.py": ("owpp_dash/controls/number_field.py", "number boxes read on the server"),
    "owpp_dash/number_input.py": ("owpp_dash/controls/number_input.py", "parse what a person typed"),
    "owpp_dash/settings.py": ("owpp_dash/controls/settings.py", "the controls' state as a link and a file"),
    "owpp_dash/settings_fields.py": ("owpp_dash/controls/settings_fields.py", "the table of settings"),
    "owpp_dash/input_hints.py": ("owpp_dash/controls/input_hints.py",
                                 "feasible slider ranges, no-effect hints"),
    # ---- owpp_dash/views: what the page shows ----
    "owpp_dash/views.py": ("owpp_dash/views/panel.py", "the view panel's tabs"),
    "owpp_dash/render.py": ("owpp_dash/views/render.py", "results -> handle updates"),
    "owpp_dash/result_views.py": ("owpp_dash/views/result_views.py", "results -> figures and texts"),
    "owpp_dash/atlas_view.py": ("owpp_dash/views/atlas_view.py", "the Atlas tab"),
    "owpp_dash/atlas_cct.py": ("owpp_dash/views/atlas_cct.py", "the Atlas tab's CCT maps"),
    "owpp_dash/control_view.py": ("owpp_dash/views/control_view.py", "what the page says about a controller"),
    "owpp_dash/lesson_view.py": ("owpp_dash/views/lesson_view.py", "the Lessons tab"),
    "owpp_dash/metrics_view.py": ("owpp_dash/views/metrics_view.py", "the metrics table"),
    "owpp_dash/share_view.py": ("owpp_dash/views/share_view.py", "the Share section"),
    "owpp_dash/teaching_view.py": ("owpp_dash/views/mode_controller_view.py",
                                   "renamed: it is the Mode & controller tab"),
    "owpp_dash/pretrain_view.py": ("owpp_dash/views/pretrain_view.py", "the status line during pre-training"),
    "owpp_dash/splash.py": ("owpp_dash/views/splash.py",
                            "the first picture drawn into the served page (built from the views)"),
    # ---- owpp_dash/content: words ----
    "owpp_dash/names.py": ("owpp_dash/content/names.py", "display names and units"),
    "owpp_dash/texts.py": ("owpp_dash/content/texts.py", "teaching texts"),
    "owpp_dash/messages.py": ("owpp_dash/content/messages.py", "errors as sentences"),
    "owpp_dash/lessons.py": ("owpp_dash/content/lessons.py", "lesson data and checks"),
    # ---- owpp_dash/page: scripts sent to the page ----
    "owpp_dash/page_script.py": ("owpp_dash/page/page_script.py", "the one sender of page scripts"),
    "owpp_dash/plotly_bundle.py": ("owpp_dash/page/plotly_bundle.py", "the page's plotly.js"),
    "owpp_dash/plotly_guard.py": ("owpp_dash/page/plotly_guard.py", "plotly purge guard script"),
    "owpp_dash/fold_keys.py": ("owpp_dash/page/fold_keys.py", "keyboard folds script"),
    "owpp_dash/first_paint.py": ("owpp_dash/page/first_paint.py", "wait for the page's first paint"),
    # ---- owpp_dash/export: the download ----
    "owpp_dash/export.py": ("owpp_dash/export/bundle.py", "renamed: the export bundle (export.bundle)"),
    "owpp_dash/export_html.py": ("owpp_dash/export/html.py", "renamed (prefix dropped): figures.html"),
    "owpp_dash/export_runs.py": ("owpp_dash/export/runs.py", "renamed (prefix dropped): runs as files"),
    "owpp_dash/zipwrite.py": ("owpp_dash/export/zipwrite.py", "the zip writer"),
    # ---- owpp_dash/scene ----
    "owpp_dash/diagram_layout.py": ("owpp_dash/scene/diagram_layout.py",
                                    "where the 3D diagram sits in the page"),
}

# Modules that stay where they are (anything else found at the top level stops the script).
STAYS: dict[str, str] = {
    "owpp_model/__init__.py": "the public API",
    "owpp_model/simulate.py": "facade (public import path owpp_model.simulate); removed in a later commit",
    "owpp_model/cache_dir.py": "the per-user cache directory, used by library and dashboard alike",
    "owpp_model/jsonsafe.py": "results -> JSON values, used by several layers",
    "owpp_dash/__init__.py": "package docstring",
    "owpp_dash/cli.py": "owpp-dash console script",
}
# Sub-packages that stay whole (modules inside them are checked only where MOVES names them).
STAYING_PACKAGES = ("owpp_model/atlas/", "owpp_model/controllers/", "owpp_model/simulation/",
                    "owpp_model/study/", "owpp_model/testing/", "owpp_dash/figures/",
                    "owpp_dash/report/", "owpp_dash/scene/")

NEW_PACKAGES: dict[str, str] = {
    "owpp_model/model": (
        "The model: parameters and their names and units, the machine, exciter, converter and\n"
        "network equations, the operating point and the linearisation. Imports nothing else\n"
        "of owpp_model (see docs/architecture.md)."),
    "owpp_model/analysis": (
        "Analysis of the linear model: eigen kernel, modal analysis, mode shapes, input-output\n"
        "selection, the Fig. 3 sweep and the feasible ranges of the operating conditions."),
    "owpp_model/controllers/lead_lag": (
        "The lead-lag damping controller: its structure and discrete implementation\n"
        "(``controller``), its tuning by optimisation (``tuning``) and the design the library\n"
        "offers (``design``: residue compensation, then the optimiser when it misses)."),
    "owpp_model/paper": (
        "The paper's studies and tables: claim 3 redone (``claim3``), claim 3 over the\n"
        "operating range (``claim3_atlas``) and the converter-model table (``converter_table``)."),
    "owpp_dash/server": (
        "The web server: the viser application, the origin and input guards, the served page\n"
        "and its cache, and the work done once at start."),
    "owpp_dash/session": (
        "One browser's session: the ``Session`` that wires controls, state, jobs and renderer,\n"
        "its plain state (``state.SessionModel``), its jobs and the latest-wins workers they run on."),
    "owpp_dash/controls": (
        "The control panel: its handles and their plain reads, the number fields, the settings\n"
        "as a link and a file, and the hints on what each input can do."),
    "owpp_dash/views": (
        "What the page shows: the view panel's tabs, the renderer that writes results into\n"
        "the handles, and one module per tab or text (atlas, controller, lessons, metrics,\n"
        "mode & controller, share, pre-training status, the splash)."),
    "owpp_dash/content": (
        "The dashboard's words: display names and units, teaching texts, error messages and\n"
        "the lessons' data."),
    "owpp_dash/page": (
        "Scripts sent to the page (one sender, ``page_script``), the vendored plotly.js bundle\n"
        "and the wait for the page's first paint."),
    "owpp_dash/export": (
        "The download: the export bundle, its runs and figures as files, and the zip writer."),
}

# Necessary non-import edits: (new path, old text, new text, why). Each must match once.
EXTRA_EDITS: list[tuple[str, str, str, str]] = [
    ("owpp_dash/page/plotly_bundle.py",
     'BUNDLE_PATH = Path(__file__).with_name("vendor") / "plotly-basic.min.js"',
     'BUNDLE_PATH = Path(__file__).resolve().parents[1] / "vendor" / "plotly-basic.min.js"',
     "owpp_dash/vendor stays (package data); the module is one level deeper"),
    ("owpp_dash/server/warmup.py",
     "_PACKAGE = Path(__file__).resolve().parent\n",
     "_PACKAGE = Path(__file__).resolve().parents[1]\n",
     "the icon scan covers the whole owpp_dash package, not only server/"),
    ("owpp_model/__init__.py",
     "``owpp_model.sweep``, ``owpp_model.simulate`` and ``owpp_model.best_pair`` are the functions (they\n"
     "shadow their modules as attributes): import the modules' other names with\n",
     "``owpp_model.sweep``, ``owpp_model.simulate`` and ``owpp_model.best_pair`` are the functions\n"
     "(``owpp_model.simulate`` shadows its module as an attribute): import the modules' other names with\n",
     "sweep and best_pair no longer shadow a module of the same name"),
    ("tests/test_architecture.py",
     '"]          # from .linear import ...',
     '"]  # from ..model.linear import ...',
     "the comment names the import it checks"),
]

# Re-wrapping of lines the longer names push past 110 characters (docstrings, comments):
# applied where found; a line that is not found is only reported by the final ruff E501 check.
SOFT_EDITS: list[tuple[str, str, str]] = [
    ("owpp_dash/controls/settings_fields.py",
     "attribute (the ``Controls`` field; a slider by name).",
     "attribute (the ``Controls`` field; a slider\n        by name)."),
    ("owpp_model/atlas/redesign.py",
     "compensation` on arrays: (sign, T1, T2), each (N,).",
     "compensation` on arrays: (sign, T1, T2),\n    each (N,)."),
    ("owpp_model/simulation/nonlinear.py",
     "ends with status :data:`~owpp_model.model.network_parts.OFFSHORE_COLLAPSE`.",
     "ends with status\n    :data:`~owpp_model.model.network_parts.OFFSHORE_COLLAPSE`."),
    ("tests/test_dash_vector.py",
     '        assert om.simulation.metrics.METRIC_LABELS["time_at_current_limit_s"][0] in '
     "client.views.metrics_md.content\n",
     '        assert (om.simulation.metrics.METRIC_LABELS["time_at_current_limit_s"][0]\n'
     "                in client.views.metrics_md.content)\n"),
    ("owpp_model/simulation/result.py",
     "response_metrics`) plus eigenvalue damping.",
     "response_metrics`) plus\n    eigenvalue damping."),
    ("tests/test_departed_client.py",
     "   # the module (the package's name is the function)",
     "  # the module; om.best_pair is the function"),
]

TEXT_SUFFIXES = (".py", ".md", ".toml", ".sh")
SCAN_DIRS = ("owpp_model", "owpp_dash", "tests", "benchmarks", "scripts", "examples")
SCAN_FILES = ("README.md", "pyproject.toml")


def _module_of(path: str) -> tuple[str, bool]:
    """Dotted module name of a package file, and whether it is a package's __init__."""
    parts = list(Path(path).with_suffix("").parts)
    if parts[-1] == "__init__":
        return ".".join(parts[:-1]), True
    return ".".join(parts), False


def _git(*args: str) -> str:
    return subprocess.run(["git", *args], cwd=ROOT, check=True, capture_output=True, text=True).stdout


def _package_files() -> list[str]:
    return sorted(str(p.relative_to(ROOT)) for pkg in PACKAGES for p in (ROOT / pkg).rglob("*.py")
                  if "__pycache__" not in p.parts)


def _bound_by_init(pkg: Path) -> set[str]:
    """Names the ``__init__`` that ``pkg`` will have binds by ``from x import name``."""
    init = next((old for old, (new, _) in MOVES.items() if new == str(pkg / "__init__.py")),
                str(pkg / "__init__.py"))
    if not (ROOT / init).is_file():
        return set()
    tree = ast.parse((ROOT / init).read_text(encoding="utf-8"))
    return {a.asname or a.name for node in ast.walk(tree)
            if isinstance(node, ast.ImportFrom) and node.module for a in node.names}


def _check_table(files: list[str]) -> None:
    missing = [p for p in MOVES if not (ROOT / p).is_file()]
    if len(missing) == len(MOVES) and all((ROOT / n).is_file() for n, _ in MOVES.values()):
        sys.exit("move_layout: this tree is already moved; nothing to do.")
    unlisted = [p for p in files if p not in MOVES and p not in STAYS
                and not p.startswith(STAYING_PACKAGES)]
    taken = [n for n, _ in MOVES.values() if (ROOT / n).exists()]
    news = [n for n, _ in MOVES.values()]
    dup = sorted({n for n in news if news.count(n) > 1})
    shadowing = [n for n in [*(new for new, _ in MOVES.values()), *NEW_PACKAGES]
                 if Path(n).stem != "__init__" and Path(n).stem in _bound_by_init(Path(n).parent)]
    new_to_old = {new: old for old, (new, _) in MOVES.items()}
    edits = [f"EXTRA_EDITS text not found exactly once in {new_to_old.get(rel, rel)}: {old!r}"
             for rel, old, _, _ in EXTRA_EDITS
             if not (ROOT / new_to_old.get(rel, rel)).is_file()
             or (ROOT / new_to_old.get(rel, rel)).read_text(encoding="utf-8").count(old) != 1]
    problems = ([f"in MOVES but not in the tree: {p}" for p in missing] + edits
                + [f"the package's __init__ binds the module's name (it would hide it): {p}"
                   for p in shadowing]
                + [f"neither in MOVES nor in STAYS (add it to the table): {p}" for p in unlisted]
                + [f"target already exists: {p}" for p in taken]
                + [f"two modules move to: {p}" for p in dup])
    if problems:
        sys.exit("move_layout: the table does not fit this tree:\n  " + "\n  ".join(problems))


class Renamer:
    """Old dotted names and paths -> new ones, from :data:`MOVES`."""

    def __init__(self, files: list[str]) -> None:
        self.old_modules = {_module_of(p)[0] for p in files}
        self.mod: dict[str, str] = {}
        for old, (new, _) in MOVES.items():
            o, n = _module_of(old)[0], _module_of(new)[0]
            if o != n:
                self.mod[o] = n
        self.paths = {old: new for old, (new, _) in MOVES.items()}
        self.shadowed = self._shadowed(files)
        self.packages = {_module_of(p)[0] for p in files if _module_of(p)[1]}
        self.bound = self._bound(files)
        names = sorted(self.mod, key=len, reverse=True)
        alt = "|".join(re.escape(n) for n in names)
        self.dotted_re = re.compile(rf"(?<![\w.])({alt})(?![\w])")
        palt = "|".join(re.escape(p[:-3]) for p in sorted(self.paths, key=len, reverse=True))
        self.path_re = re.compile(rf"(?<![\w/.])({palt})\.py\b")

    @staticmethod
    def _shadowed(files: list[str]) -> set[str]:
        """``pkg.name`` where ``pkg/__init__`` binds ``name`` to a non-module (a function)."""
        out: set[str] = set()
        for p in files:
            mod, is_pkg = _module_of(p)
            if not is_pkg:
                continue
            for node in ast.parse((ROOT / p).read_text(encoding="utf-8")).body:
                if isinstance(node, ast.ImportFrom) and node.module:
                    out.update(f"{mod}.{a.asname or a.name}" for a in node.names)
        return out

    @staticmethod
    def _bound(files: list[str]) -> dict[str, set[str]]:
        """Package -> the names its ``__init__`` binds by any ``from ... import`` (still attributes)."""
        out: dict[str, set[str]] = {}
        for p in files:
            mod, is_pkg = _module_of(p)
            if is_pkg:
                out[mod] = {a.asname or a.name
                            for node in ast.parse((ROOT / p).read_text(encoding="utf-8")).body
                            if isinstance(node, ast.ImportFrom) for a in node.names}
        return out

    def aliases(self, tree: ast.AST, old_mod: str | None, old_is_pkg: bool) -> dict[str, str]:
        """Local name -> old package it is bound to (``import owpp_model as om`` ...)."""
        out: dict[str, str] = {}
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                out.update({a.asname: a.name for a in node.names if a.asname and a.name in self.packages})
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    if old_mod is None:
                        continue
                    base = old_mod.split(".") if old_is_pkg else old_mod.split(".")[:-1]
                    base = base[: len(base) - (node.level - 1)]
                    mod = ".".join(base + ([node.module] if node.module else []))
                else:
                    mod = node.module or ""
                out.update({a.asname or a.name: f"{mod}.{a.name}" for a in node.names
                            if f"{mod}.{a.name}" in self.packages})
        return out

    def alias_text(self, s: str, aliases: dict[str, str]) -> str:
        """``om.params.X`` -> ``om.model.params.X`` where ``om`` is a package alias."""
        if not aliases:
            return s
        alt = "|".join(re.escape(a) for a in sorted(aliases, key=len, reverse=True))

        def sub(m: re.Match[str]) -> str:
            alias, chain = m.group(1), m.group(2)[1:].split(".")
            pkg = aliases[alias]
            for k in range(len(chain), 0, -1):
                head = ".".join([pkg, *chain[:k]])
                if head not in self.mod:
                    continue
                parent, _, leaf = head.rpartition(".")
                if leaf in self.bound.get(parent, set()):
                    return m.group(0)               # still an attribute of the package
                new = self.mod[head]
                if not new.startswith(pkg + "."):
                    raise SystemExit(f"move_layout: {m.group(0)!r}: {head} leaves {pkg}; rewrite by hand")
                return ".".join([alias, new[len(pkg) + 1:], *chain[k:]])
            return m.group(0)

        return re.sub(rf"(?<![\w.])({alt})((?:\.\w+)+)", sub, s)

    def new_name(self, dotted: str) -> str:
        parts = dotted.split(".")
        for k in range(len(parts), 0, -1):
            head = ".".join(parts[:k])
            if head in self.mod:
                return ".".join([self.mod[head], *parts[k:]])
        return dotted

    # ---- text ----
    def _dotted_sub(self, m: re.Match[str]) -> str:
        name, s, i, j = m.group(1), m.string, m.start(), m.end()
        if name in self.shadowed:
            after = s[j:j + 1]
            before = s[max(0, i - 8):i]
            module_like = (after in (".", '"', "'") or re.search(r"(from|import|-m)\s+$", before)
                           or before.endswith(":mod:`"))
            if not module_like:
                return name
        return self.mod[name]

    def text(self, s: str) -> str:
        s = self.dotted_re.sub(self._dotted_sub, s)
        return self.path_re.sub(lambda m: self.paths[m.group(1) + ".py"], s)

    # ---- imports ----
    def _is_submodule(self, dotted: str) -> bool:
        return dotted in self.old_modules and dotted not in self.shadowed

    def _relative(self, target: str, new_mod: str, new_is_pkg: bool) -> str:
        pkg = new_mod.split(".") if new_is_pkg else new_mod.split(".")[:-1]
        t = target.split(".")
        common = 0
        while common < min(len(pkg), len(t)) and pkg[common] == t[common]:
            common += 1
        return "." * (len(pkg) - common + 1) + ".".join(t[common:])

    def import_from(self, node: ast.ImportFrom, seg: str, old_mod: str, old_is_pkg: bool,
                    new_mod: str, new_is_pkg: bool, indent: str | None) -> str | None:
        if node.level:
            base = old_mod.split(".") if old_is_pkg else old_mod.split(".")[:-1]
            base = base[: len(base) - (node.level - 1)]
            old_base = ".".join(base + ([node.module] if node.module else []))
        else:
            old_base = node.module or ""

        def spell(target: str) -> str:
            return self._relative(target, new_mod, new_is_pkg) if node.level else target

        def moved_sub(name: str) -> bool:
            sub = f"{old_base}.{name}"
            return name != "*" and self._is_submodule(sub) and sub in self.mod

        new_base = self.new_name(old_base)
        if not any(moved_sub(a.name) for a in node.names):
            head = re.match(r"from\s+\.*[\w.]*", seg)
            assert head is not None, seg
            new = "from " + spell(new_base) + seg[head.end():]
            return None if new == seg else new
        groups: dict[str, list[str]] = {}
        for a in node.names:
            if moved_sub(a.name):
                parent, _, leaf = self.new_name(f"{old_base}.{a.name}").rpartition(".")
                alias = a.asname or a.name
                groups.setdefault(parent, []).append(leaf if leaf == alias else f"{leaf} as {alias}")
            else:
                groups.setdefault(new_base, []).append(
                    a.name if a.asname is None else f"{a.name} as {a.asname}")
        lines = [f"from {spell(t)} import {', '.join(names)}" for t, names in groups.items()]
        return ("\n" + indent).join(lines) if indent is not None else "; ".join(lines)

    def import_(self, node: ast.Import, seg: str) -> str | None:
        names = [(self.new_name(a.name), a.asname) for a in node.names]
        if all(n == a.name for (n, _), a in zip(names, node.names, strict=True)):
            return None
        return "import " + ", ".join(n if al is None else f"{n} as {al}" for n, al in names)


def _offsets(src: str) -> list[int]:
    out, pos = [0], 0
    for line in src.splitlines(keepends=True):
        pos += len(line.encode("utf-8"))
        out.append(pos)
    return out


def rewrite_python(src: str, r: Renamer, old_mod: str | None, old_is_pkg: bool,
                   new_mod: str | None, new_is_pkg: bool) -> str:
    """Imports rewritten with the AST, every other old dotted name or path with the text pass."""
    raw = src.encode("utf-8")
    line_at = _offsets(src)
    spans: list[tuple[int, int, str]] = []
    tree = ast.parse(src)
    aliases = r.aliases(tree, old_mod, old_is_pkg)

    def text(t: str) -> str:
        return r.alias_text(r.text(t), aliases)

    for node in ast.walk(tree):
        if not isinstance(node, ast.Import | ast.ImportFrom):
            continue
        a = line_at[node.lineno - 1] + node.col_offset
        b = line_at[node.end_lineno - 1] + node.end_col_offset
        seg = raw[a:b].decode("utf-8")
        indent = raw[line_at[node.lineno - 1]:a].decode("utf-8")
        if isinstance(node, ast.Import):
            new = r.import_(node, seg)
        elif node.level and old_mod is None:
            new = None
        else:
            new = r.import_from(node, seg, old_mod or "", old_is_pkg, new_mod or "", new_is_pkg,
                                indent if not indent.strip() else None)
        spans.append((a, b, seg if new is None else new))
    out, pos = [], 0
    for a, b, seg_text in sorted(spans):
        out.append(text(raw[pos:a].decode("utf-8")))
        out.append(seg_text)
        pos = b
    out.append(text(raw[pos:].decode("utf-8")))
    return "".join(out)


def _scan_targets() -> list[Path]:
    me = Path(__file__).resolve()
    found = [p for d in SCAN_DIRS for p in (ROOT / d).rglob("*") if p.is_file()
             and p.suffix in TEXT_SUFFIXES and "__pycache__" not in p.parts and p.resolve() != me]
    found += [p for p in (ROOT / "docs").glob("*.md")]
    found += [ROOT / f for f in SCAN_FILES if (ROOT / f).is_file()]
    return sorted(set(found))


def _move() -> None:
    for old, (new, _) in MOVES.items():
        (ROOT / new).parent.mkdir(parents=True, exist_ok=True)
        _git("mv", old, new)
    for pkg, doc in NEW_PACKAGES.items():
        init = ROOT / pkg / "__init__.py"
        if not init.exists():
            init.write_text(f'"""{doc}\n"""\n', encoding="utf-8")


def _rewrite_all(r: Renamer) -> list[Path]:
    new_to_old = {new: old for old, (new, _) in MOVES.items()}
    changed: list[Path] = []
    for path in _scan_targets():
        rel = str(path.relative_to(ROOT))
        src = path.read_text(encoding="utf-8")
        if path.suffix != ".py":
            out = r.text(src)
        elif rel.startswith(PACKAGES):
            old_mod, old_pkg = _module_of(new_to_old.get(rel, rel))
            new_mod, new_pkg = _module_of(rel)
            out = rewrite_python(src, r, old_mod, old_pkg, new_mod, new_pkg)
        else:
            out = rewrite_python(src, r, None, False, None, False)
        if out != src:
            path.write_text(out, encoding="utf-8")
            changed.append(path)
    return changed


def _edits() -> list[Path]:
    changed: list[Path] = []
    for rel, old, new, why in EXTRA_EDITS:
        path = ROOT / rel
        src = path.read_text(encoding="utf-8")
        if src.count(old) != 1:
            sys.exit(f"move_layout: EXTRA_EDITS: expected one {old!r} in {rel} ({why}); "
                     f"found {src.count(old)}. The tree is half-moved: `git reset --hard` and fix the table.")
        path.write_text(src.replace(old, new), encoding="utf-8")
        changed.append(path)
    for rel, old, new in SOFT_EDITS:
        path = ROOT / rel
        src = path.read_text(encoding="utf-8") if path.is_file() else ""
        if src.count(old) == 1:
            path.write_text(src.replace(old, new), encoding="utf-8")
            changed.append(path)
        else:
            print(f"move_layout: re-wrap not applied (text not found once): {rel}: {old!r}")
    return changed


def _ruff(changed: list[Path]) -> None:
    py = sorted({str(p) for p in changed if p.suffix == ".py"}
                | {str(ROOT / p / "__init__.py") for p in NEW_PACKAGES})
    subprocess.run([sys.executable, "-m", "ruff", "check", "--select", "I", "--fix", "--quiet", *py],
                   cwd=ROOT, check=False)
    long = subprocess.run([sys.executable, "-m", "ruff", "check", "--select", "E501",
                           "--output-format", "concise", *py], cwd=ROOT, capture_output=True, text=True)
    if long.returncode:
        print("move_layout: lines now longer than the limit; re-wrap them by hand before the commit:\n"
              + long.stdout)


def main() -> None:
    if _git("status", "--porcelain").strip():
        sys.exit("move_layout: the working tree is not clean; commit or stash first.")
    files = _package_files()
    _check_table(files)
    r = Renamer(files)
    _move()
    changed = _rewrite_all(r) + _edits()
    _ruff(changed)
    _git("add", "-A", "--", *PACKAGES, *SCAN_DIRS[2:], "docs", *SCAN_FILES)
    print(f"move_layout: {len(MOVES)} modules moved, {len(NEW_PACKAGES)} packages made, "
          f"{len(set(changed))} files rewritten. Check with ruff and the tests, then commit alone.")


if __name__ == "__main__":
    main()
