"""USD export and import with usd-core: UsdGeom prims for viewers, UsdPhysics schemas for physics tools.

``UsdRecorder`` samples every live body's pose (one batch read per frame, no per-body device reads)
and writes, on ``save()``, a stage with one prim per body::

    /World                              Xform, the default prim (rotateX 90 when up_axis="Z")
    /World/PhysicsScene                 UsdPhysics.Scene: gravity direction and magnitude
    /World/PhysicsMaterials/material_k  UsdShade.Material + PhysicsMaterialAPI, one per distinct
                                        (friction, restitution) pair
    /World/bodies/body_<slot>_<gen>     Xform: time-sampled xformOp:translate (float3) and
                                        xformOp:orient (quatf, w first); visibility samples;
                                        dynamic bodies: RigidBodyAPI (time-sampled physics:velocity
                                        [m/s] and physics:angularVelocity [deg/s]) + MassAPI
    /World/bodies/body_<slot>_<gen>/geom
                                        the shape: Cube (size 2, xformOp:scale = half extents),
                                        Sphere (radius), Capsule / Cylinder (radius,
                                        height = 2·half_height, axis Y), Cone (likewise, translated
                                        half_height / 2 up: UsdGeom centres it at half height,
                                        warpbody at its centroid), plane = a one-quad Mesh
                                        (PLANE_HALF_SIZE) with MeshCollisionAPI "none", a convex
                                        hull = its Mesh (vertices in the body frame, its faces)
                                        with MeshCollisionAPI "convexHull"; CollisionAPI,
                                        constant primvars:displayColor, physics material binding,
                                        warpbody:collisionGroup / collisionMask (int) when the
                                        filter bits are not Bullet's defaults
    /World/joints/joint_<k>             one UsdPhysics joint per constraint (Spherical, Revolute,
                                        Prismatic, Fixed or a generic Joint with LimitAPIs; see
                                        ``_export_joints``), not time-sampled

Static bodies carry CollisionAPI only (no RigidBodyAPI), the UsdPhysics convention for static
colliders. ``load_usd`` reads a stage back through usd-core's UsdPhysics parser
(``UsdPhysicsLoadStageFromPrimRange``), builds a World in one ``create_bodies`` call and adds the
joints as warpbody constraints.

Host buffers of a recorder (numpy, grown per frame; nothing lives on the device):

==================  ===========  ==============  ==================================================
buffer              dtype        unit            shape / meaning
==================  ===========  ==============  ==================================================
_times              float64      time code       (frames,) time × fps of each recorded frame
_frame_body         int32        -               per frame (live,): recorder body id of each row
_frame_pos          float32      m               per frame (live, 3) positions (slot order)
_frame_rot          float32      -               per frame (live, 4) rotations (x, y, z, w)
_frame_lin          float32      m/s             per frame (live, 3) linear velocities
_frame_ang          float32      rad/s           per frame (live, 3) angular velocities
_slot_body          int64        -               (capacity,) recorder body id last seen in a slot
_slot_generation    int64        -               (capacity,) generation of that body (-1: none)
_first / _last      int32        frame index     (bodies,) first and last frame a body was alive
_constraints        list         -               the world's constraints at the last record()
==================  ===========  ==============  ==================================================

The package: ``export`` (UsdRecorder), ``load`` (load_usd, validate_usd), ``joints`` (the
constraint ↔ UsdPhysics joint mapping, both ways), ``filters`` (collision groups → filter bits),
``report`` (every UsdPhysics attribute: honoured, warns or raises) and ``common`` (units, usd-core's
modules).
"""

from .common import PLANE_HALF_SIZE, USD_EXTENSIONS  # noqa: F401
from .export import UsdRecorder  # noqa: F401
from .joints import LIMIT_INFINITY  # noqa: F401
from .load import load_usd, validate_usd  # noqa: F401
