"""Exceptions raised by the simulation package."""


class SimError(Exception):
    """Base class of every error the ``sim`` package raises on purpose."""


class MotionError(SimError, ValueError):
    """A motion file or motion object is invalid; the message names file, SEQ, joint and problem."""


class ExportTooLarge(MotionError):
    """A motion's export would be larger than its readers accept; ``size`` is its bytes."""

    def __init__(self, message: str, size: int) -> None:
        super().__init__(message)
        self.size = size


class ModelError(SimError, ValueError):
    """The robot model or an environment option is invalid."""


class Diverged(SimError):
    """The simulation became numerically unstable."""


class RobotRegistrationError(SimError, ImportError):
    """A robot registered from outside the tree (``sim.robots``) could not be: the message names
    its module. Defined here, not in ``sim.robots``, so a command line can catch it without
    importing the registry that raises it."""
