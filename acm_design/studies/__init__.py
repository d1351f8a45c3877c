"""Stage 5, studies: everything that computes a study from simulations and analyses and
returns its data -- the delay claim over T (``delay_sweep``), the sampling-rate sweep
(``rate_sweep``), the interpretations of the paper ranked against Table 2
(``reproduce``), design sweeps (``sweep``), the tightest guarantee over Q
(``tighten_study``), Table 2's rows (``table``) and the paper's claims checked
(``claims``).  Nothing here formats text, draws or writes a file: the renderers of
:mod:`acm_design.outputs` take these results.
"""
