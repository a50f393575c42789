"""The one exception family for user-facing checks."""


class SimcarError(ValueError):
    """A problem with the user's input: the message says what is wrong and how to fix it.

    A `ValueError`, so library callers can catch either. The CLI prints it as one line on
    stderr and exits with status 2.
    """
