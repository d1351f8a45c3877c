"""Stage 4, simulation: the closed loop of any controller, compiled, and its runner.

``integrate`` (RK4), ``closed_loop`` (plant + controller + delay composed
into one step/chunk Function), ``codegen`` (C generation, compilation, the
toolchain and the on-disk cache), ``experiments`` (Table 1 as data),
``runspec`` (what one run needs, built by a pure function), ``simulate``
(the runner, metrics, divergence), ``batch`` (many runs of one controller in
one compiled, threaded call, metrics only), ``guarantees`` (Theorem 2.1 along
a run), ``sampled`` (the sampled-data loop), ``verdict`` (a run's stability
verdict with its margin).
"""
