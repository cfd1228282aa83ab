"""One browser's session: the ``Session`` that wires controls, state, jobs and renderer,
its plain state (``state.SessionModel``), its jobs and the latest-wins workers they run on.
"""
