"""Analysis of the linear model: eigen kernel, modal analysis, mode shapes, input-output
selection, the Fig. 3 sweep and the feasible ranges of the operating conditions.
"""
