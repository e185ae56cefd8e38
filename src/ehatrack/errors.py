"""Errors raised for bad input.

Every check on user input raises :class:`EhatrackError` (a ``ValueError``) with
a message that says what is wrong and what is expected; the CLI prints it and
exits non-zero without a traceback.
"""


class EhatrackError(ValueError):
    """Invalid input or a design that cannot be built, with a readable message."""
