"""The dashboard's pure pipeline: control values -> ``owpp_model`` results.

Import from the defining modules: the small-signal side is
:mod:`owpp_dash.pipeline.analysis` (``DashInputs``, ``analyse``, ``Analysis``, ...), the
time-domain side :mod:`owpp_dash.pipeline.runs` (``ControllerSpec``, ``run_simulation``, ...),
the neural controller's weights :mod:`owpp_dash.pipeline.neural_weights` and the run
descriptions :mod:`owpp_dash.pipeline.run_info`. This package re-exports nothing (issue 22).
"""
