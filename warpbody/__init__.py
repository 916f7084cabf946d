"""warpbody: Bullet-style rigid-body physics whose hot paths are NVIDIA Warp kernels.

>>> import warpbody as wb
>>> world = wb.World(gravity=(0.0, -9.81, 0.0))
>>> box = world.create_body(wb.Box((1, 1, 1)), mass=1.0, position=(0, 10, 0))
>>> world.step(1 / 60)
1

Quiet by default: Warp's banner, kernel-load lines and (for a CPU world) its CUDA driver warning are
not printed. ``WARPBODY_VERBOSE=1`` (or ``wb.set_log_level("info")``) shows them; see warpbody/log.py.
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

# Before anything initializes Warp: its log level (WARPBODY_VERBOSE; quiet by default).
from .log import apply_environment as _apply_log_environment  # noqa: E402

_apply_log_environment()

from . import scenes  # noqa: E402
from .app import App, NoDisplayError  # noqa: E402  (tkinter is imported only by App.run)
from .bodies import (  # noqa: E402
    ALL_FILTER,
    CHARACTER_FILTER,
    DEBRIS_FILTER,
    DEFAULT_FILTER,
    KINEMATIC_FILTER,
    SENSOR_TRIGGER,
    SHARED_WORLD,
    STATIC_FILTER,
)
from .camera import Camera  # noqa: E402
from .debug_draw import (  # noqa: E402
    DBG_DRAW_AABB,
    DBG_DRAW_CONSTRAINT_LIMITS,
    DBG_DRAW_CONSTRAINTS,
    DBG_DRAW_CONTACT_POINTS,
    DBG_DRAW_FRAMES,
    DBG_DRAW_NORMALS,
    DBG_DRAW_WIREFRAME,
    DBG_NO_DEACTIVATION,
    DBG_NO_DEBUG,
    DebugDrawer,
    DebugDrawModes,
)
from .errors import (InvalidArgumentError, InvalidHandleError, MissingDependencyError, SimulationError,  # noqa: E402
                     WarpbodyError, WarpbodyWarning)
from .handles import Body, BodyArray  # noqa: E402
from .island import (  # noqa: E402
    ACTIVE,
    ACTIVE_TAG,
    DISABLE_DEACTIVATION,
    DISABLE_SIMULATION,
    ISLAND_SLEEPING,
    WANTS_DEACTIVATION,
    ActivationState,
)
from .log import get_log_level, set_log_level  # noqa: E402
from .joints import (  # noqa: E402
    CFM,
    ERP,
    STOP_CFM,
    STOP_ERP,
    FixedConstraint,
    Generic6DofConstraint,
    HingeConstraint,
    PointToPointConstraint,
    SliderConstraint,
    Transform,
    cfm_erp_from_frequency,
    cfm_erp_from_spring,
    frequency_from_cfm_erp,
    spring_from_cfm_erp,
)
from .picking import Picker  # noqa: E402
from .narrowphase import ContactManifold, collide  # noqa: E402
from .render import Recorder, render, render_worlds, save_png  # noqa: E402
from .raycast import RayCastAllResult, RayCastResult, RayHit  # noqa: E402
from .shapes import Box, Capsule, Compound, Cone, ConvexHull, Cylinder, Material, Plane, Shape, Sphere, TriangleMesh  # noqa: E402
from .snapshot import Snapshot, load_world  # noqa: E402
from .usd import UsdRecorder, load_usd, validate_usd  # noqa: E402
from .contacts import Contacts  # noqa: E402
from .world import World  # noqa: E402

__all__ = [
    "World", "Camera", "Body", "BodyArray", "Shape", "Box", "Sphere", "Capsule", "Cylinder", "Cone", "ConvexHull", "Compound", "TriangleMesh",
    "Plane", "Material",
    "WarpbodyError", "InvalidArgumentError", "InvalidHandleError", "MissingDependencyError", "scenes", "collide",
    "ContactManifold", "Contacts", "ActivationState", "ACTIVE", "ACTIVE_TAG", "ISLAND_SLEEPING", "WANTS_DEACTIVATION",
    "DISABLE_DEACTIVATION", "DISABLE_SIMULATION", "Transform", "Generic6DofConstraint",
    "PointToPointConstraint", "HingeConstraint", "SliderConstraint", "FixedConstraint", "ERP", "STOP_ERP",
    "CFM", "STOP_CFM", "cfm_erp_from_frequency", "frequency_from_cfm_erp", "cfm_erp_from_spring",
    "spring_from_cfm_erp", "Picker", "UsdRecorder", "load_usd", "validate_usd", "WarpbodyWarning", "SimulationError",
    "DebugDrawer", "DebugDrawModes", "DBG_NO_DEBUG", "DBG_DRAW_WIREFRAME", "DBG_DRAW_AABB", "DBG_DRAW_CONTACT_POINTS",
    "DBG_NO_DEACTIVATION", "DBG_DRAW_CONSTRAINTS", "DBG_DRAW_CONSTRAINT_LIMITS", "DBG_DRAW_NORMALS",
    "DBG_DRAW_FRAMES", "render", "save_png", "Recorder",
    "RayHit", "RayCastResult", "RayCastAllResult", "DEFAULT_FILTER", "STATIC_FILTER", "KINEMATIC_FILTER",
    "DEBRIS_FILTER", "SENSOR_TRIGGER", "CHARACTER_FILTER", "ALL_FILTER", "set_log_level", "get_log_level",
    "App", "NoDisplayError", "Snapshot", "load_world", "SHARED_WORLD", "render_worlds",
]
__version__ = "0.1.0"
