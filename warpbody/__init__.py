"""warpbody: Bullet-style rigid-body physics whose hot paths are NVIDIA Warp kernels.

>>> import warpbody as wb
>>> world = wb.World(gravity=(0.0, -9.81, 0.0))
>>> box = world.create_body(wb.Box((1, 1, 1)), mass=1.0, position=(0, 10, 0))
>>> world.step(1 / 60)
1
"""

import importlib.util as _ilu
import os as _os
import sys as _sys

# The device code lives in the top-level kernels/ folder, installed as warpbody.kernels. Running
# from a source checkout without installing, map it by hand.
if _ilu.find_spec(__name__ + ".kernels") is None:  # pragma: no cover - source checkout only
    _kdir = _os.path.join(_os.path.dirname(_os.path.dirname(_os.path.abspath(__file__))), "kernels")
    _spec = _ilu.spec_from_file_location(
        __name__ + ".kernels", _os.path.join(_kdir, "__init__.py"), submodule_search_locations=[_kdir]
    )
    _mod = _ilu.module_from_spec(_spec)
    _sys.modules[__name__ + ".kernels"] = _mod
    _spec.loader.exec_module(_mod)

from . import scenes  # noqa: E402
from .bodies import (  # noqa: E402
    ALL_FILTER,
    CHARACTER_FILTER,
    DEBRIS_FILTER,
    DEFAULT_FILTER,
    KINEMATIC_FILTER,
    SENSOR_TRIGGER,
    STATIC_FILTER,
)
from .camera import Camera  # noqa: E402
from .errors import InvalidArgumentError, InvalidHandleError, WarpbodyError  # noqa: E402
from .handles import Body, BodyArray  # noqa: E402
from .island import (  # noqa: E402
    ACTIVE,
    ACTIVE_TAG,
    DISABLE_DEACTIVATION,
    DISABLE_SIMULATION,
    ISLAND_SLEEPING,
    WANTS_DEACTIVATION,
)
from .narrowphase import ContactManifold, collide  # noqa: E402
from .raycast import RayCastAllResult, RayCastResult, RayHit  # noqa: E402
from .shapes import Box, Capsule, Cylinder, Plane, Shape, Sphere  # noqa: E402
from .world import Contacts, World  # noqa: E402

__all__ = [
    "World", "Camera", "Body", "BodyArray", "Shape", "Box", "Sphere", "Capsule", "Cylinder", "Plane",
    "WarpbodyError", "InvalidArgumentError", "InvalidHandleError", "scenes", "collide",
    "ContactManifold", "Contacts", "ACTIVE", "ACTIVE_TAG", "ISLAND_SLEEPING", "WANTS_DEACTIVATION",
    "DISABLE_DEACTIVATION", "DISABLE_SIMULATION", "RayHit", "RayCastResult", "RayCastAllResult",
    "DEFAULT_FILTER", "STATIC_FILTER", "KINEMATIC_FILTER", "DEBRIS_FILTER", "SENSOR_TRIGGER",
    "CHARACTER_FILTER", "ALL_FILTER",
]
__version__ = "0.1.0"
