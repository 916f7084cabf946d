"""Mouse picking: the Bullet book's pick / drag / release, as a 6-DOF constraint to a world point.

pick(x, y) casts the camera's picking ray (static bodies skipped), keeps the hit point in the body's
local frame (inverse centre-of-mass transform × hit point) and holds it with a
``Generic6DofConstraint`` to the world: linear axes locked at the pivot, angular axes locked at the
body's orientation at pick time (``lock_angular=False`` frees them), STOP_CFM 0.5 and STOP_ERP 0.5
on all six axes as in the Bullet book. While held the body is DISABLE_DEACTIVATION (it never sleeps).
drag(x, y) moves the world pivot to camera position + unit ray direction × the distance at pick
time. release() removes the constraint and restores the body's activation state, so it can sleep.

The pull is capped (``max_force``, default ``MAX_FORCE_WEIGHTS`` × the body's weight): a box
dragged into a wall presses on it with at most that force instead of launching or tunnelling.
``force`` is the force the picker applied to the body in the last step.
"""

import numpy as np

from . import island
from . import validation as _v
from .errors import InvalidArgumentError
from .joints import STOP_CFM, STOP_ERP, Generic6DofConstraint, Transform

PICK_CFM = 0.5
PICK_ERP = 0.5
MAX_FORCE_WEIGHTS = 20.0  # default cap: 20 × m·|g| (lifts at ~19 g, never more)


class Picker:
    """Pick / drag / release bodies under the mouse of ``camera`` (see the module docstring).
    ``max_force`` [N] caps the pull (None: MAX_FORCE_WEIGHTS × the held body's weight);
    ``world_index``: the world it picks in, in a ``World(worlds=n)`` (needed there)."""

    def __init__(self, world, camera, lock_angular=True, max_force=None, world_index=None):
        from .camera import Camera
        from .raycast import ray_worlds

        _v.world(world)
        if not isinstance(camera, Camera):
            raise InvalidArgumentError(f"camera must be a wb.Camera, got {camera!r}")
        ray_worlds(world, world_index, 1, "world_index")  # (checked now: a World of several needs it)
        self.world, self.camera, self.world_index = world, camera, world_index
        self.lock_angular = _v.flag(lock_angular, "lock_angular")
        self._max_force = None if max_force is None else _v.positive_or_inf(max_force, "max_force")
        self.constraint = None
        self.body = None
        self._distance = 0.0
        self._saved_state = None

    @property
    def is_holding(self):
        """True while a body is held."""
        self._forget_if_gone()
        return self.constraint is not None

    def _forget_if_gone(self):
        """The constraint left the world (the held body was destroyed, or someone removed it):
        nothing is held any more, and a surviving body gets its activation state back."""
        if self.constraint is not None and not self.constraint.is_added:
            body = self.body
            self.constraint = self.body = None
            if body is not None and body.is_valid:
                self._restore(body)

    def pick(self, x, y):
        """Grab the first dynamic body under pixel (x, y); returns its handle or None. A body held
        before is let go (only once the new ray is known to be valid)."""
        ray_from, ray_to = self.camera.picking_ray(_v.scalar(x, "x"), _v.scalar(y, "y"))  # one pixel
        hit = self.world.ray_test(ray_from, ray_to, exclude_static=True, world=self.world_index)
        if self.constraint is not None:
            self.release()
        if not hit.has_hit:
            return None
        body = hit.body
        pose = body.transform
        pivot_local = pose.inverse().transform_point(hit.point)
        # frame B keeps the body's orientation at pick time, which the locked angular axes hold
        c = Generic6DofConstraint(body, Transform(pivot_local), None, Transform(hit.point, pose.rotation))
        if not self.lock_angular:
            c.set_angular_limits((1.0, 1.0, 1.0), (-1.0, -1.0, -1.0))
        c.set_param(STOP_CFM, PICK_CFM)
        c.set_param(STOP_ERP, PICK_ERP)
        weight = body.mass * float(np.linalg.norm(self.world.gravity))
        c.max_force = self._max_force or MAX_FORCE_WEIGHTS * max(weight, body.mass * 9.81)
        self._saved_state = body.activation_state
        self.world.set_activation_states(body, island.DISABLE_DEACTIVATION)
        self.world.add_constraint(c)
        self.constraint, self.body = c, body
        self._distance = float(np.linalg.norm(hit.point - ray_from))
        return body

    def drag(self, x, y):
        """Move the held point under pixel (x, y), at the distance it was picked from."""
        ray_from, ray_to = self.camera.picking_ray(_v.scalar(x, "x"), _v.scalar(y, "y"))  # refused, held or not
        self._forget_if_gone()
        if self.constraint is None:
            return
        d = ray_to - ray_from
        self.constraint.frame_b.origin = ray_from + d / np.linalg.norm(d) * self._distance

    def release(self):
        """Let go: the constraint goes and the body may sleep again."""
        if self.constraint is None:
            return
        c, body = self.constraint, self.body
        self.constraint = self.body = None
        if c.is_added:
            self.world.remove_constraint(c)
        if body.is_valid:
            self._restore(body)

    def _restore(self, body):
        restore = self._saved_state
        if restore in (island.ISLAND_SLEEPING, island.WANTS_DEACTIVATION, None):
            restore = island.ACTIVE_TAG  # let go in mid-air: it must fall first
        self.world.set_activation_states(body, restore)
        self.world.activate(body)

    @property
    def max_force(self):
        """[N] the cap of the current (or next) pick; None: the default multiple of the weight."""
        if self.constraint is not None:
            return self.constraint.max_force
        return self._max_force

    @max_force.setter
    def max_force(self, f):
        self._max_force = _v.positive_or_inf(f, "max_force")
        if self.constraint is not None:
            self.constraint.max_force = self._max_force

    @property
    def force(self):
        """[N] (3,) world-frame force the picker applied to the held body in the last step (zeros
        when nothing is held); a read-only copy."""
        self._forget_if_gone()
        if self.constraint is None:
            return _v.read_only(np.zeros(3))
        return self.constraint.applied_force

    @property
    def target(self):
        """[m] (3,) the world point the pivot is pulled towards (None when nothing is held); a
        read-only copy (``drag`` moves it)."""
        self._forget_if_gone()
        return None if self.constraint is None else self.constraint.frame_b.origin
