"""The one exception type for bad user input.

:class:`InputError` is a :class:`ValueError` whose message is a single line that
names the field, the value and, where one applies, the paper's assumption that
fails.  The command-line interface prints it without a traceback and exits 2;
anything else that escapes is a bug and keeps its traceback.
"""


class InputError(ValueError):
    """Bad input from a user or a data file (one-line message)."""


class CheckFailed(Exception):
    """A design that fails a check of the paper's assumptions (exit status 1).

    Not bad input: the values are valid, the design they describe does not
    satisfy an assumption (e.g. Assumption 2.1).  The message is one line
    naming the failing checks with their figures.
    """


#: the signals (SIGINT, SIGTERM) the running command received, in order (empty: none):
#: appended by the command line's handler, which also raises at once.  An interrupt
#: raised inside a call into a library (CasADi's C++, a thread pool) can come back as
#: another exception and be lost; a long loop calls :func:`stop_if_signalled` between its
#: steps so that it still stops.
SIGNALLED: list[int] = []


def stop_if_signalled() -> None:
    """Raise KeyboardInterrupt if the command was signalled (see :data:`SIGNALLED`; the
    command line maps it back to the signal's exit status, 130 or 143)."""
    if SIGNALLED:
        raise KeyboardInterrupt
