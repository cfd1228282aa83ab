"""Test oracles: slow, independent computations the fast code is checked against.

Not part of the library's interface and not imported by it. ``reference``
(core): the nonlinear model integrated by scipy's ``solve_ivp`` between every
event and controller sample. ``toy_plant`` (neural): a toy oscillator plant.
"""
