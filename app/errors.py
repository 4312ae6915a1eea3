"""Domain errors of the session layer. Plain exceptions: only the API routers map them to HTTP.

Every error carries one line that names what was wrong (the field, the name or the id), so a
router can hand it to the client as it is. ``sim.errors.MotionError`` is the motion reader's own
error and is passed through unchanged (its text already names file, SEQ, joint and problem).
"""

from __future__ import annotations


class AppError(Exception):
    """Base of the errors the session layer raises on purpose.

    Attributes:
        message: One line for the client.
        field: The input field at fault, when there is one (e.g. ``"alpha"``).
    """

    def __init__(self, message: str, *, field: str | None = None) -> None:
        super().__init__(message)
        self.message = message.replace("\r", " ").replace("\n", " ")
        self.field = field

    def __str__(self) -> str:
        return self.message


class InvalidInput(AppError):
    """A value, name or combination of inputs is not acceptable (HTTP 422)."""


class KindUnavailable(InvalidInput):
    """A job kind (or wind mode) whose simulation code is not there yet (HTTP 422)."""


class NotFound(AppError):
    """A well-formed name or id that does not exist (HTTP 404)."""


class PreconditionFailed(AppError):
    """An If-Match / If-None-Match precondition does not hold: a stale write (HTTP 412)."""


class Conflict(AppError):
    """The request clashes with the current state, e.g. copying onto an existing name (HTTP 409)."""


class QueueFull(AppError):
    """The job queue already holds its maximum of waiting jobs (HTTP 429)."""


class TooLarge(AppError):
    """An input over its size limit (HTTP 413)."""


class WorkspaceBusy(AppError):
    """Another server already works on this workspace directory."""
