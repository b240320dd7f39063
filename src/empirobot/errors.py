"""The project's error types.

The command line prints an `EmpirobotError` as one clear line and exits non-zero, without a
traceback; anything else is a bug and keeps its traceback.

Two kinds matter to the learning loop (rule 3 of the paper's empirical control):
- `MoveRefused`: the arm refused a target (joint limits, pulse range, out of reach, into the
  table) before anything moved. The output "cannot be carried out": rule 3 lowers its
  reliability.
- everything else during a move (a serial timeout, a lost board, a stop request): a fault of
  the machine or the user's word, never evidence about the output. It ends the run.
"""

from __future__ import annotations

import errno


class EmpirobotError(Exception):
    """A problem the user can fix; the message names what was wrong."""


class ModelFileError(EmpirobotError):
    """A model file that is missing, of another format, damaged or of the wrong shape."""


class MoveRefused(EmpirobotError):
    """A move the arm refused before moving (limits, pulse range, reach, collision)."""


class RunStopped(EmpirobotError):
    """The run was stopped on request (STOP button, signal); the arm has been stopped."""


class NotFittedError(EmpirobotError, RuntimeError, AttributeError):
    """A network (BPNet, ART1, PartIdentifier) used before it learned anything. An
    AttributeError too, so `hasattr` on a learned attribute such as `templates_` is False,
    as in scikit-learn; `empirobot.nets.bpnet.NotFittedError` and
    `empirobot.nets.art1.NotFittedError` are this class."""


def user_message(exc: BaseException) -> tuple[str, int] | None:
    """The one line for stderr and the exit code for an error the user can fix (an
    EmpirobotError 1, an OSError such as a full disk or a read-only folder 1, out of memory
    1, Ctrl-C 130, a closed pipe 141 and no line), or None for a bug (which keeps its
    traceback)."""
    if isinstance(exc, EmpirobotError):
        return f"error: {exc}", 1
    if isinstance(exc, KeyboardInterrupt):
        return "interrupted", 130
    if isinstance(exc, MemoryError):
        return "error: out of memory: an input or an option is too large for this machine", 1
    if isinstance(exc, BrokenPipeError):
        return "", 141  # the reader of our output went away (e.g. `| head`): say nothing
    if isinstance(exc, OSError):
        name = errno.errorcode.get(exc.errno or 0, "")
        where = f"{exc.filename}: " if exc.filename else ""
        text = exc.strerror or str(exc) or type(exc).__name__
        return f"error: {where}{text}{f' ({name})' if name else ''}", 1
    return None
