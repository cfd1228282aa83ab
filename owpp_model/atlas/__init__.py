"""The robustness atlas: every controller over a grid of operating points.

- :mod:`.grid`: the grid over two of Pw, Qw, P, Vt, infeasible cells kept with their limit;
- :mod:`.loop`: batched plant pairs, lead-lag state spaces, closed loops and their modes;
- :mod:`.redesign`: the lead-lag re-designed at every cell, batched;
- :mod:`.neural_frozen`: the pre-trained neural controller, weights frozen, linearised and
  closed with the sampled plant (the optional ``neural_frozen`` controller);
- :mod:`.small_signal`: ζ_min and the EM eigenvalue per controller and cell;
- :mod:`.swing`: whether a fault run is transiently stable (first swing and back swing after
  clearing), decided within the swings, so independent of the simulation window;
- :mod:`.post_fault`: ζ_min of the post-fault equilibrium's closed loop (small-signal
  stability after the fault, reported beside the CCT);
- :mod:`.transient`: per cell, one fault run's metrics and the (transient) critical clearing
  time, many runs at once through the batched simulator (:func:`run_batched`) or a loop
  (:func:`run_each`);
- :mod:`.window`: the CCT against the simulation window, with the transient criterion and
  with synchronism to ``t_end`` (the criterion before issue 21);
- :mod:`.maps`: :func:`small_signal_atlas`, the whole small-signal map in one call, in memory;
- :mod:`.transient_map`: :func:`transient_atlas`, the CCT map in one call, in memory, with
  progress and cancellation (the study's chunk computation on one chunk).

The study runner (chunks, processes, Dask, the result file) is :mod:`owpp_model.study`;
the definitions are in ``docs/atlas.md``.
"""

from .atlas_map import AtlasMap, small_signal_atlas
from .grid import (
    ATLAS_AXES,
    LIMITS,
    SEARCH_RANGES,
    AtlasError,
    AtlasGrid,
    CellStates,
    atlas_grid,
    axis_range,
    limit_name,
    solve_cells,
)
from .neural_frozen import FrozenNeural, frozen_neural
from .small_signal import (
    KNOWN_CONTROLLERS,
    OPTIONAL_CONTROLLERS,
    SMALL_SIGNAL_CONTROLLERS,
    AtlasDesign,
    SmallSignalMap,
    design_controllers,
    small_signal_map,
)
from .transient import (
    FaultSpec,
    critical_clearing_time,
    critical_clearing_times,
    run_batched,
    run_each,
    transient_cell,
)
from .transient_map import TRANSIENT_MAP_CONTROLLERS, TransientMap, transient_atlas

__all__ = ["ATLAS_AXES", "KNOWN_CONTROLLERS", "LIMITS", "OPTIONAL_CONTROLLERS", "SEARCH_RANGES",
           "SMALL_SIGNAL_CONTROLLERS", "FrozenNeural", "frozen_neural",
           "TRANSIENT_MAP_CONTROLLERS", "AtlasDesign",
           "AtlasError", "AtlasGrid", "AtlasMap", "CellStates", "FaultSpec", "SmallSignalMap", "atlas_grid",
           "axis_range", "critical_clearing_time", "critical_clearing_times", "design_controllers",
           "limit_name", "run_batched", "run_each",
           "small_signal_atlas", "small_signal_map", "solve_cells", "transient_atlas", "transient_cell",
           "TransientMap"]
