"""warpbody's exception types. Every check runs before any state changes, so a raised error
leaves the world as it was."""


class WarpbodyError(Exception):
    """Base class of every error warpbody raises on purpose."""


class InvalidArgumentError(WarpbodyError, ValueError):
    """A value, vector, quaternion, shape or array has the wrong form or is out of range."""


class InvalidHandleError(WarpbodyError, KeyError):
    """A handle refers to a destroyed body, a reused slot, or another world."""

    def __str__(self):  # KeyError would quote the message
        return str(self.args[0]) if self.args else "invalid handle"


class MissingDependencyError(WarpbodyError, ImportError):
    """An optional library a feature needs is not installed (the message names the extra)."""


class WarpbodyWarning(UserWarning):
    """Something worked but likely not as meant (e.g. a rendered frame that shows nothing)."""


class SimulationError(WarpbodyError, RuntimeError):
    """A fixed step produced a non-finite pose or velocity (``World.on_non_finite == "raise"``).

    The world is left as it was before that step (see ``World.on_non_finite`` for what is kept);
    ``bodies`` holds the handles of the bodies that went non-finite, ``step`` the number the failed
    step would have had (``world.step_count + 1``)."""

    def __init__(self, message, bodies=None, step=None):
        super().__init__(message)
        self.bodies, self.step = bodies, step
