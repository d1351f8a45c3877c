"""Stage 2, the design analysis before any simulation.

``design`` (settings from the experiments file), ``error_system`` (A, B of
(3.17), poles, Lyapunov P of (2.5)), ``uncertainty`` (c, b1-b4, theta),
``bounds`` (Theorem 2.1), ``compensator`` (Remarks 3.4-3.5),
``environments`` (environment -> true and nominal arm, uncertainty constants
computed once), ``checks`` (:func:`analyze`: all of it, PASS/FAIL).
"""

from acm_design.analysis.checks import Analysis, analyze, format_text

__all__ = ["Analysis", "analyze", "format_text"]
