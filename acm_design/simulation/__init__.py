"""Stage 4, simulation: the closed loop of any controller, compiled, and its runner.

``closed_loop`` (plant + controller + delay composed into one step/chunk
Function; the RK4 step is :mod:`acm_design.integrators`), ``delay_mode`` (how
the delay acts), ``codegen`` (C generation, compilation, the artifact store),
``toolchain`` (the compiler, its flags, a library's key), ``build_folders``
(the cache folder and the build folders in it), ``experiments`` (Table 1 as
data), ``runspec`` (what one run needs, built by a pure function),
``simulate`` (the runner, metrics, divergence), ``batch`` (many runs of one
controller in one compiled, threaded call, metrics only), ``guarantees``
(Theorem 2.1 along a run), ``sampled`` (the sampled-data loop), ``verdict`` (a
run's stability verdict with its margin).
"""
