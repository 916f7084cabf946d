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


class WarpbodyWarning(UserWarning):
    """Something worked but likely not as meant (e.g. a rendered frame that shows nothing)."""
