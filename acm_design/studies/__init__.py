"""Stage 5, studies: everything that computes a study from simulations and analyses and
returns its data -- the delay claim over T (``delay_sweep``), the sampling-rate sweep
(``rate_sweep``), the interpretations of the paper ranked against Table 2
(``reproduce``), design sweeps (``sweep``), the tightest guarantee over Q
(``tighten_study``), Table 2's rows (``table``), the paper's claims checked
(``claims``), the Monte Carlo study (``montecarlo`` and its ``montecarlo_*`` parts)
and everything the design report shows (``report_results``).  Nothing here draws or
writes a file; a study's verdict sentence (the delay claim's, a progress line) is part
of its data.  The renderers of :mod:`acm_design.outputs` take these results.
"""
