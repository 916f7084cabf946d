"""What load_usd does with every UsdPhysics attribute: honours it, warns that it does not, or raises.

``ATTRIBUTES`` classifies every property of every UsdPhysics schema in usd-core (tests/test_usd.py
checks that the table covers the installed schema registry, so a new attribute cannot slip by
unclassified, and that each "warns" and "raises" entry does so when authored):

- "honoured": read and simulated as the author meant (or, for a hint such as
  excludeFromArticulation, meaningless to warpbody's maximal-coordinate joints);
- "warns": read, not honoured; an authored value that would change the simulation gives a
  ``WarpbodyWarning`` naming the prim and the attribute (``warn_unhonoured``);
- "raises": what warpbody cannot simulate at all; load_usd raises InvalidArgumentError naming the
  prim (or the whole scene could not mean what its author meant).

Multiple-apply schemas (DriveAPI, LimitAPI) list their property names without the instance prefix.
UsdGeom's imageable attributes (proxyPrim, purpose, visibility) on joints are not physics: a joint
is never drawn."""

import math
import warnings

from ..errors import WarpbodyWarning

H, W, R = "honoured", "warns", "raises"
_JOINT = {"physics:body0": H, "physics:body1": H, "physics:breakForce": R, "physics:breakTorque": R,
          "physics:collisionEnabled": H, "physics:excludeFromArticulation": H, "physics:jointEnabled": H,
          "physics:localPos0": H, "physics:localPos1": H, "physics:localRot0": H, "physics:localRot1": H,
          "proxyPrim": H, "purpose": H, "visibility": H}
ATTRIBUTES = {
    "PhysicsArticulationRootAPI": {"": W},  # the API itself: joints stay maximal-coordinate
    "PhysicsCollisionAPI": {"physics:collisionEnabled": R, "physics:simulationOwner": W},
    "PhysicsCollisionGroup": {"collection:colliders": H, "collection:colliders:excludes": H,
                              "collection:colliders:expansionRule": H, "collection:colliders:includeRoot": H,
                              "collection:colliders:includes": H, "collection:colliders:membershipExpression": H,
                              "collection:colliders:mode": H, "physics:filteredGroups": H,
                              "physics:invertFilteredGroups": H, "physics:mergeGroup": H},
    "PhysicsDistanceJoint": {k: R for k in (*_JOINT, "physics:maxDistance", "physics:minDistance")},  # the joint raises
    "PhysicsDriveAPI": {"physics:damping": H, "physics:maxForce": H, "physics:stiffness": H,
                        "physics:targetPosition": H, "physics:targetVelocity": H, "physics:type": H},
    "PhysicsFilteredPairsAPI": {"physics:filteredPairs": H},
    "PhysicsFixedJoint": dict(_JOINT),
    "PhysicsJoint": dict(_JOINT),
    "PhysicsLimitAPI": {"physics:high": H, "physics:low": H},
    # a rigid body's own mass frame is honoured (usd/mass.py); a collider's own, and principalAxes
    # without diagonalInertia, warn
    "PhysicsMassAPI": {"physics:centerOfMass": W, "physics:density": H, "physics:diagonalInertia": W,
                       "physics:mass": H, "physics:principalAxes": W},
    "PhysicsMaterialAPI": {"physics:density": H, "physics:dynamicFriction": H, "physics:restitution": H,
                           "physics:staticFriction": W},
    "PhysicsMeshCollisionAPI": {"physics:approximation": H},  # those it maps inexactly warn (load.py)
    "PhysicsPrismaticJoint": {**_JOINT, "physics:axis": H, "physics:lowerLimit": H, "physics:upperLimit": H},
    "PhysicsRevoluteJoint": {**_JOINT, "physics:axis": H, "physics:lowerLimit": H, "physics:upperLimit": H},
    "PhysicsRigidBodyAPI": {"physics:angularVelocity": H, "physics:kinematicEnabled": R,
                            "physics:rigidBodyEnabled": H, "physics:simulationOwner": W,
                            "physics:startsAsleep": H, "physics:velocity": H},
    "PhysicsScene": {"physics:gravityDirection": H, "physics:gravityMagnitude": H},
    "PhysicsSphericalJoint": {**_JOINT, "physics:axis": H, "physics:coneAngle0Limit": R,
                              "physics:coneAngle1Limit": R},
}


def _warn(prim, what, why):
    warnings.warn(f"load_usd: {prim.GetPath()}: {what} is not honoured ({why})", WarpbodyWarning, stacklevel=4)


def warn_unhonoured(stage):
    """One WarpbodyWarning per prim and attribute that ``ATTRIBUTES`` marks "warns" and whose
    authored value would change the simulation (MassAPI's are reported where they are read,
    load.py)."""
    from pxr import UsdPhysics

    for prim in stage.Traverse():
        if prim.HasAPI(UsdPhysics.ArticulationRootAPI):
            _warn(prim, "PhysicsArticulationRootAPI", "its joints are simulated as maximal-coordinate "
                  "constraints, which drift slightly where a reduced-coordinate articulation is exact")
        for api in (UsdPhysics.CollisionAPI, UsdPhysics.RigidBodyAPI):
            if prim.HasAPI(api):
                rel = prim.GetRelationship("physics:simulationOwner")
                if rel and rel.GetTargets():
                    _warn(prim, "physics:simulationOwner", "warpbody simulates every body in one scene")
                    break
        if prim.GetTypeName() == "GeomSubset":  # (UsdPhysics has per-face materials; warpbody, per collider)
            rel = prim.GetRelationship("material:binding:physics")
            if rel and rel.GetTargets():
                _warn(prim, "material:binding:physics", "a face subset's own physics material: its collider's "
                      "material applies to every face")
        if prim.HasAPI(UsdPhysics.MaterialAPI):
            m = UsdPhysics.MaterialAPI(prim)
            static, dynamic = m.GetStaticFrictionAttr(), m.GetDynamicFrictionAttr()
            if static.HasAuthoredValue() and not math.isclose(static.Get(), dynamic.Get() or 0.0, rel_tol=1e-6):
                _warn(prim, "physics:staticFriction", "warpbody has one Coulomb coefficient, the dynamic one")
