"""USD import of a body's mass: UsdPhysics' mass (mass, else density × volume) and MassAPI's mass
frame on the rigid body prim (centerOfMass, principalAxes, diagonalInertia), honoured as the
body's shape (a hull or a compound with its own centre of mass and axes) and create_body's inertia."""

import math
import warnings

import numpy as np

from ..errors import InvalidArgumentError, WarpbodyWarning
from ..shapes import Box, Compound, ConvexHull, _quat_matrix

# an authored frame within these of the solid's is the solid's (float32 attributes, what UsdRecorder writes)
CENTER_TOLERANCE = 1e-6  # [× the body's size]
INERTIA_TOLERANCE = 1e-3  # [× the tensor's trace]


def with_center_of_mass(shape, com, centre):
    """``shape`` (a Box centred at ``centre`` or a ConvexHull, in its collider's frame) with its
    centre of mass at ``com`` (same frame)."""
    if isinstance(shape, Box):
        corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=np.float64)
        return ConvexHull(corners * np.asarray(shape.half_extents) + centre, center_of_mass=com)
    return ConvexHull(shape.points, center_of_mass=com)


def mass_of(api, shapes, L, M, path):
    """Mass [kg] by UsdPhysics' rules (mass, else density × volume) from usd-core's
    RigidBodyAPI.ComputeMassProperties, with warpbody's shape volumes."""
    from pxr import Gf, UsdPhysics

    def mass_info(prim):
        shape = shapes[str(prim.GetPath())][0]
        vol = shape.volume() / L**3  # in stage units
        info = UsdPhysics.RigidBodyAPI.MassInformation()
        info.volume = vol
        inertia = shape.principal_inertia(1.0) * vol / L**2  # unit density
        info.inertia = Gf.Matrix3f(*np.diag(inertia).ravel().tolist())
        info.centerOfMass = Gf.Vec3f(0.0)
        info.localPos = Gf.Vec3f(0.0)
        info.localRot = Gf.Quatf(1.0)
        return info

    mass = api.ComputeMassProperties(mass_info)[0] * M
    if not mass > 0.0 or not math.isfinite(mass):
        raise InvalidArgumentError(f"load_usd: {path}: the rigid body's mass is {mass} (author "
                                   "physics:mass or a density)")
    return float(mass)


DEFAULT_DENSITY = 1000.0  # [kg/m³] UsdPhysics' density where none is authored
SHARE_TOLERANCE = 1e-6  # colliders' mass shares within this of their volumes' are a uniform solid


def collider_masses(stage, body, cols, shapes, L, M, material_density):
    """Each collider's share of a body of several: its mass by UsdPhysics' rules, in the stage's
    mass units (its MassAPI mass, else its volume times a density: its own MassAPI density, else
    the body prim's, else its physics material's (``material_density``: collider path → density or
    None), else 1000 kg/m³). None when the shares are the colliders' volumes' (a uniform solid)."""
    from pxr import UsdPhysics

    def own(prim, name):
        if not prim.HasAPI(UsdPhysics.MassAPI):
            return 0.0
        a = prim.GetAttribute(name)
        v = a.Get() if a and a.HasAuthoredValue() else None
        return float(v) if v is not None and math.isfinite(v) and v > 0.0 else 0.0

    body_density = own(body, "physics:density")
    volumes = np.array([shapes[c][0].volume() / L**3 for c in cols])  # stage units
    masses = []
    for c, v in zip(cols, volumes):
        prim = stage.GetPrimAtPath(c)
        m = own(prim, "physics:mass")
        if m == 0.0:
            d = own(prim, "physics:density") or body_density or (material_density.get(c) or 0.0) or \
                DEFAULT_DENSITY * L**3 / M
            m = d * v
        masses.append(m)
    masses = np.array(masses)
    if np.max(np.abs(masses / masses.sum() - volumes / volumes.sum())) <= SHARE_TOLERANCE:
        return None
    return masses


def _authored(prim):
    """The body prim's own MassAPI frame as authored, in its units: (centerOfMass or None,
    principalAxes (x, y, z, w) or None, diagonalInertia or None); UsdPhysics' "not set" values
    (-inf centre, a zero quaternion, zero inertia) are None."""
    from pxr import UsdPhysics

    if not prim.HasAPI(UsdPhysics.MassAPI):
        return None, None, None
    api = UsdPhysics.MassAPI(prim)

    def get(attr):
        return attr.Get() if attr and attr.HasAuthoredValue() else None

    c, q, d = get(api.GetCenterOfMassAttr()), get(api.GetPrincipalAxesAttr()), get(api.GetDiagonalInertiaAttr())
    c = np.array(c, dtype=np.float64) if c is not None and all(math.isfinite(x) for x in c) else None
    if q is not None:
        q = np.array([*q.GetImaginary(), q.GetReal()], dtype=np.float64)
        n = float(np.linalg.norm(q))
        q = q / n if n > 0.0 and math.isfinite(n) else None
    d = None if d is None else np.array(d, dtype=np.float64)
    if d is not None and np.all(np.isfinite(d)) and np.all(d == 0.0):
        d = None  # UsdPhysics' "not set"
    if d is not None and not (np.all(np.isfinite(d)) and np.all(d >= 0.0)):  # (a 0 locks its axis, as in PhysX)
        raise InvalidArgumentError(f"load_usd: {prim.GetPath()}: physics:diagonalInertia must be >= 0, "
                                   f"got {d.tolist()}")
    return c, q, d


def _tensor(rotation, moments):
    r = _quat_matrix(rotation)
    return r @ np.diag(moments) @ r.T


def mass_frame(prim, children, mass, L, M, scale, masses=None):
    """The body prim's MassAPI frame honoured: ``children`` are the body's colliders as
    (shape, wb.Transform) in its prim's frame [m], ``mass`` its mass [kg], ``L`` metres per stage
    unit, ``M`` kilograms per unit and ``scale`` the prim's world scale (3,). Returns (shape,
    inertia, honoured): shape is None where the uniform solid of the colliders is what is
    authored (or nothing is), else a wb.Compound of the children with the authored centre of mass
    and, where diagonalInertia is authored, principalAxes (identity when unset) as its axes, and
    inertia [kg m²] the authored moments (else None); honoured names the body's attributes taken.
    ``masses``: the colliders' shares (collider_masses; None: by volume)."""
    c_a, q_a, d_a = _authored(prim)
    honoured = set()
    if c_a is None and d_a is None:
        return None, None, honoured
    solid = Compound(children, masses=masses)
    size = max(max(solid.half_extents), float(np.max(np.abs(solid.center))))
    moved = False
    if c_a is not None:
        honoured.add("physics:centerOfMass")
        c_a = c_a * L * np.asarray(scale, dtype=np.float64)
        moved = float(np.max(np.abs(c_a - solid.center))) > CENTER_TOLERANCE * max(size, float(np.max(np.abs(c_a))))
    about = Compound(children, center_of_mass=c_a, masses=masses) if moved else solid
    if d_a is not None:
        honoured.update(("physics:diagonalInertia", "physics:principalAxes"))
        s = np.asarray(scale, dtype=np.float64)
        if np.ptp(s) > 1e-6 * float(np.max(s)):
            warnings.warn(f"load_usd: {prim.GetPath()}: physics:diagonalInertia on a non-uniformly scaled body is "
                          "scaled by the geometric mean of its scale", WarpbodyWarning, stacklevel=5)
        d = d_a * M * (L * float(np.prod(s)) ** (1.0 / 3.0)) ** 2
        axes = np.array([0.0, 0.0, 0.0, 1.0]) if q_a is None else q_a
        own = _tensor(about.rotation, about.principal_inertia(mass))
        if moved or np.max(np.abs(_tensor(axes, d) - own)) > INERTIA_TOLERANCE * np.trace(own):
            return Compound(children, center_of_mass=c_a if moved else None, principal_axes=axes, masses=masses), d, \
                honoured
    return (about if moved else None), None, honoured


def warn_mass_frame(prim, shapes, mass, L, M, honoured=()):
    """MassAPI attributes warpbody does not honour, by prim and attribute: the body's principalAxes
    without diagonalInertia (the solid's axes are its principal ones), and the mass frames of its
    colliders (warpbody's compound is of uniform density): unless they are UsdPhysics' "not set" or
    what warpbody uses anyway (identity axes, the solid's inertia). ``honoured``: the body's own
    attributes mass_frame took."""
    from pxr import Usd, UsdPhysics

    solid = None
    for p in Usd.PrimRange(prim):
        if str(p.GetPath()) in shapes:
            solid = np.sort(shapes[str(p.GetPath())][0].principal_inertia(mass))
            break

    def same_inertia(v):
        got = np.sort(np.array(v, dtype=np.float64)) * M * L * L
        return solid is not None and np.allclose(got, solid, rtol=1e-3, atol=1e-12)

    unset = {"physics:centerOfMass": lambda v: not all(math.isfinite(x) for x in v) or max(map(abs, v)) < 1e-12,
             "physics:principalAxes": lambda v: v.GetReal() == 0.0 and v.GetImaginary().GetLength() == 0.0 or (
                 abs(v.GetReal()) > 1.0 - 1e-9),
             "physics:diagonalInertia": lambda v: max(map(abs, v)) == 0.0 or same_inertia(v)}
    for p in Usd.PrimRange(prim):
        if p != prim and p.HasAPI(UsdPhysics.RigidBodyAPI):
            continue  # another body's
        if not p.HasAPI(UsdPhysics.MassAPI):
            continue
        for name, is_unset in unset.items():
            if p == prim and name in honoured:
                continue
            attr = p.GetAttribute(name)
            if attr and attr.HasAuthoredValue() and not is_unset(attr.Get()):
                why = ("without physics:diagonalInertia the solid's principal axes are used" if p == prim else
                       "a collider's own mass frame: warpbody's body takes each collider's mass or density, as a "
                       "solid of that density")
                warnings.warn(f"load_usd: {p.GetPath()}: {name} is not honoured ({why})", WarpbodyWarning,
                              stacklevel=5)
