"""Atlas studies: a grid of operating points × controllers, in chunks, locally or on Dask, into one file.

``run_study(StudySpec(...), "atlas.nc")`` is the library call; ``owpp-study``
(:mod:`owpp_model.study.cli`) the command. See ``docs/atlas.md``.
"""

from .dataset import load_study
from .runner import StudyRun, code_version, plan_study, run_study
from .spec import FORMAT_VERSION, StudyArgumentError, StudySpec
from .store import StudyResumeError

__all__ = ["FORMAT_VERSION", "StudyArgumentError", "StudyResumeError", "StudyRun", "StudySpec",
           "code_version", "load_study", "plan_study", "run_study"]
