"""The model: parameters and their names and units, the machine, exciter, converter and
network equations, the operating point and the linearisation. Imports nothing else
of owpp_model (see docs/architecture.md).
"""
