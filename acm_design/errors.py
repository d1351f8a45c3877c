"""The one exception type for bad user input.

:class:`InputError` is a :class:`ValueError` whose message is a single line that
names the field, the value and, where one applies, the paper's assumption that
fails.  The command-line interface prints it without a traceback and exits 2;
anything else that escapes is a bug and keeps its traceback.
"""


class InputError(ValueError):
    """Bad input from a user or a data file (one-line message)."""
