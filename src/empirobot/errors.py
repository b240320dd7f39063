"""The project's error type for user mistakes (bad files, bad arguments, bad configuration).

The command line prints an `EmpirobotError` as one clear line and exits non-zero, without a
traceback; anything else is a bug and keeps its traceback.
"""


class EmpirobotError(Exception):
    """A problem the user can fix; the message names what was wrong."""


class ModelFileError(EmpirobotError):
    """A model file that is missing, of another format, damaged or of the wrong shape."""
