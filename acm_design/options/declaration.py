"""How a user-settable quantity is declared: :class:`Option` and its valid :class:`Range`."""

from __future__ import annotations

from dataclasses import dataclass, replace

#: how a value is read: from the command line, a design file or the Python API
KINDS = ("matrix", "vector", "float", "int", "whole_or_none", "text", "choice", "flag", "append")


@dataclass(frozen=True)
class Range:
    """A closed or half-open interval with a unit and a reason.

    Attributes
    ----------
    low, high : float
        Bounds.
    low_open : bool
        ``low`` itself is excluded (``(low, high]``).
    integer : bool
        Only whole numbers.
    unit : str
        Unit shown in messages (``"s"``, ``"kg"``).
    why : str
        The assumption or reason behind the bound, shown in messages.
    where : str
        The options and file fields it applies to (for the docs' valid ranges).
    """

    low: float
    high: float
    low_open: bool = False
    integer: bool = False
    unit: str = ""
    why: str = ""
    where: str = ""

    def text(self) -> str:
        """The interval as text, e.g. ``(0, 1e+06]``."""
        return f"{'(' if self.low_open else '['}{self.low:g}, {self.high:g}]"


@dataclass(frozen=True)
class Option:
    """One user-settable quantity.

    Attributes
    ----------
    name : str
        Its name in the Python API, in design files and in messages
        (``"filter_pole"``).
    flag : str
        The command line's spelling (``"--filter-pole"``); ``""`` for a field
        that only a file or the Python API sets (``theta0``).  Its argparse
        attribute is :attr:`dest`.
    kind : {"matrix", "vector", "float", "int", "whole_or_none", "text", "choice", "flag", "append"}
        ``matrix``: a scalar (x I), a diagonal ``a,b,c`` or JSON rows;
        ``vector``: a list of numbers (files and API only); ``whole_or_none``:
        a whole number or ``none`` (``digits``); ``flag``: on when
        given; ``append``: text, repeatable (a list).
    help : str
        One line for ``--help`` and the docs.
    symbol : str
        The paper's symbol and equation, where it has one.
    unit : str
        Unit of the value ("" for none).
    choices : tuple of str
        The values a ``choice`` takes.
    default : object
        The command line's default; None: not given (the one that applies is
        the experiments file's, the study's or the model file's).
    required : bool
        The command needs it.
    attribute : str
        The argparse attribute where argparse's own spelling would not do ("" otherwise).
    valid : Range, optional
        The values it may take (for a matrix: its entries); checked before
        anything is computed.
    limit : str
        The key of its range in :data:`acm_design.limits.RANGES` ("": the name).
    table : str
        Where the experiments file keeps it: ``"gains"``, ``"design_sets"`` (per
        design set) or ``"analysis"``; "" for none.
    fallback : object
        A design field's value when neither an option nor a file gives one.
    size : {"", "n", "p", "3n"}
        A matrix's or vector's size: the joints n, the estimated parameters p
        of (3.21) or the error states 3n of (3.16).
    search : bool
        How the worst-case searches of Assumptions 3.1-3.2 run: not part of a
        design's identity (``is_papers_design`` ignores it).
    aliases : tuple of str
        Old command-line spellings, accepted for one release with a warning.
    old_name : str
        The old name in design files, experiments files and the API (warned).
    """

    name: str
    flag: str
    kind: str
    help: str
    symbol: str = ""
    unit: str = ""
    choices: tuple = ()
    default: object = None
    required: bool = False
    attribute: str = ""
    valid: Range | None = None
    limit: str = ""
    table: str = ""
    fallback: object = None
    size: str = ""
    search: bool = False
    aliases: tuple = ()
    old_name: str = ""

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"option {self.name}: kind {self.kind!r} not one of {KINDS}")
        if self.flag and not self.flag.startswith("--"):
            raise ValueError(f"option {self.name}: flag {self.flag!r} must start with --")
        if any(not a.startswith("--") for a in self.aliases):
            raise ValueError(f"option {self.name}: aliases {self.aliases} must start with --")

    @property
    def dest(self) -> str:
        """The argparse attribute of the option: ``attribute``, or the flag as argparse
        spells it (``--box-margin`` -> ``box_margin``, ``--Lambda`` -> ``Lambda``)."""
        return self.attribute or (self.flag[2:].replace("-", "_") if self.flag else self.name)

    @property
    def range_key(self) -> str:
        """The key of its range in :data:`acm_design.limits.RANGES`."""
        return self.limit or self.name

    @property
    def help_text(self) -> str:
        """The help of ``--help``: :attr:`help`, and the old spellings it still answers to."""
        old = f" ({', '.join(self.aliases)}: deprecated)" if self.aliases else ""
        return self.help + old

    def but(self, **changes) -> Option:
        """The same option as another command shows it (its own help or default)."""
        return replace(self, **changes)
