"""Stage 2, the design analysis before any simulation.

``design`` (settings from the experiments file), ``error_system`` (A, B of
(3.17), poles, Lyapunov P of (2.5)), ``uncertainty`` (c, b1-b4, theta),
``bounds`` (Theorem 2.1), ``compensator`` (Remarks 3.4-3.5),
``environments`` (environment -> true and nominal arm, uncertainty constants
computed once), ``checks`` (:func:`analyze`: all of it, PASS/FAIL).
"""

__all__ = ["Analysis", "analyze", "format_text"]


def __getattr__(name):  # loaded on first use: importing analysis.design stays cheap
    if name in __all__:
        from acm_design.analysis import checks

        return getattr(checks, name)
    raise AttributeError(f"module 'acm_design.analysis' has no attribute {name!r}")
