"""The lead-lag damping controller: its structure and discrete implementation
(``controller``), its tuning by optimisation (``tuning``) and the design the library
offers (``design``: residue compensation, then the optimiser when it misses).
"""
