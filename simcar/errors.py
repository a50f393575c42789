"""The one exception type that the command line turns into a one-line error."""


class SimcarError(Exception):
    """A problem with the user's input: the message says what is wrong and how to fix it.

    The CLI prints it as one line on stderr and exits with status 2.
    """
