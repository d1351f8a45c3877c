"""How the computational delay T of Section 4 acts: the one declaration of the delay modes.

``none``: no delay; ``model``: the model-based terms N_o, D_o of the control law
use the state T late (the paper's reading); ``loop``: the whole torque is T
late; ``sampled``: the controller runs every T with a zero-order hold
(:mod:`acm_design.simulation.sampled`).  The compiled closed loop takes the mode
as the runtime number :attr:`DelayMode.code`, so no mode recompiles.
"""

from __future__ import annotations

from enum import Enum

from acm_design.errors import InputError


class DelayMode(str, Enum):
    """A delay mode; a member equals its text (``DelayMode.LOOP == "loop"``), so files,
    options and JSON keep the text.  :meth:`parse` is the one check of a user's mode."""

    NONE = "none"
    MODEL = "model"
    LOOP = "loop"
    SAMPLED = "sampled"

    @property
    def code(self) -> int:
        """The value of the closed loop's runtime input ``mode`` (0, 1, 2, 3)."""
        return list(DelayMode).index(self)

    @classmethod
    def parse(cls, value, label: str = "", known=None) -> DelayMode:
        """The mode ``value`` names, among ``known`` (default: every mode), else a one-line
        InputError naming ``label`` (the option or field)."""
        known = tuple(cls) if known is None else tuple(cls(k) for k in known)
        try:
            mode = cls(value)
        except ValueError:
            mode = None
        if mode not in known:
            names = ", ".join(k.value for k in known)
            where = f"{label} = {value!r}: delay mode" if label else f"delay mode {value!r}"
            raise InputError(f"{where} unknown (known: {names})")
        return mode


#: mode -> the runtime input's value, as the compiled closed loop reads it
DELAY_MODES = {m.value: m.code for m in DelayMode}
#: the modes in which a delay acts (all but none)
ACTING = tuple(m.value for m in DelayMode if m is not DelayMode.NONE)
