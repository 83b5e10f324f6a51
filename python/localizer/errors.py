"""The error a user can act on: bad files, bad parameters, bad input data."""


class LocalizerError(ValueError):
    """Raised for input a user can fix (a missing or malformed file, a bad parameter).

    The command line prints its message and exits non-zero, without a traceback.
    """
