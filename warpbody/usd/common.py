"""What the USD export and import share: usd-core's modules, units, the z-up rotation."""

import math

import numpy as np

PLANE_HALF_SIZE = 100.0  # [m] half side of the quad that shows (and exports) an infinite plane
USD_EXTENSIONS = (".usd", ".usda", ".usdc")
_DEG = 180.0 / math.pi
# rotation taking warpbody's y-up frame to a z-up stage: +90° about x (quaternion x, y, z, w)
_Y_TO_Z = np.array([math.sin(math.pi / 4), 0.0, 0.0, math.cos(math.pi / 4)])


def _pxr():
    try:
        from pxr import Gf, Sdf, Usd, UsdGeom, UsdPhysics, UsdShade, Vt
    except ImportError as e:  # pragma: no cover - usd-core is a dependency
        raise ImportError("USD support needs usd-core: pip install usd-core") from e
    return Gf, Sdf, Usd, UsdGeom, UsdPhysics, UsdShade, Vt
