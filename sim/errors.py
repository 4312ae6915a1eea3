"""Exceptions raised by the simulation package."""


class SimError(Exception):
    """Base class of every error the ``sim`` package raises on purpose."""


class MotionError(SimError, ValueError):
    """A motion file or motion object is invalid; the message names file, SEQ, joint and problem."""


class ModelError(SimError, ValueError):
    """The robot model or an environment option is invalid."""


class Diverged(SimError):
    """The simulation became numerically unstable."""
