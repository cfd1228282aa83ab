"""owpp-dash: the interactive viser dashboard over :mod:`owpp_model`.

Start it with the ``owpp-dash`` console script (:mod:`owpp_dash.cli`). The
GUI holds no physics: :mod:`owpp_dash.pipeline` calls ``owpp_model`` and
:mod:`owpp_dash.figures` turns numbers into plots.
"""

__all__: list[str] = []
