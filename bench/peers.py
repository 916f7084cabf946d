"""The peers of the benchmarks: a warpbody world replicated body by body in pybullet, MuJoCo and PhysX.

``build_pybullet(world, hz, iterations)``, ``build_mujoco(world, hz, iterations)`` and
``build_physx(world, hz, solver, position_iterations, velocity_iterations)`` read the live
bodies of a warpbody World (shape, mass, inertia, pose, friction, restitution; the world is never
stepped) and return a peer with one interface:

    .step()                 one fixed step of 1/hz
    .positions()            (n, 3) centres of the dynamic bodies, in the warpbody world's slot order
    .rotations()            (n, 4) quaternions (x, y, z, w) of the same bodies
    .set_sleeping(enabled)  allow / forbid deactivation of every dynamic body; True if supported
    .nudge(index, velocity) give dynamic body ``index`` a linear velocity [m/s] (and wake it)
    .close()
    .settings               dict of what the peer was built with (for benchmark reports)

Every peer keeps warpbody's frame (y up, the world's gravity vector as it is); capsules and cylinders,
which run along local z in pybullet and MuJoCo, are turned by -90 deg about x so they run along y
(PhysX: see below). Bodies are built with sleeping disabled; call ``set_sleeping(True)`` to measure
"asleep".

Peer settings (fair-comparison choices):
- pybullet: maximal-coordinate rigid bodies (btRigidBody, like warpbody's bodies; pybullet's default
  createMultiBody makes a btMultiBody), linear and angular damping 0 (pybullet's default linear
  damping 0.04 would slow free fall ~13 % per second), fixedTimeStep 1/hz, numSubSteps 0,
  numSolverIterations = iterations, other solver settings pybullet's defaults. Bullet combines
  friction and restitution of a pair as the product; with ``mix="match"`` (default) each body gets
  sqrt(mu) so the pair gets warpbody's sqrt(mu_a mu_b) (restitution: exact for equal pairs only,
  warpbody takes the max). ``mix="raw"`` passes the coefficients through (0.6 x 0.6 = 0.36).
  Inertia: warpbody's principal moments via localInertiaDiagonal.
- MuJoCo: free joints, explicit <inertial> (mass + warpbody's principal moments), solver Newton,
  ``iterations`` iterations, cone pyramidal (MuJoCo's default), condim 3, geom friction
  "mu 0.005 0.0001" (pairs take the max: equal to warpbody's sqrt for equal coefficients).
  MuJoCo has no restitution coefficient: restitution is ignored (``settings["restitution"]``).
  Sleeping is MuJoCo's island sleeping (mjENBL_SLEEP, MuJoCo >= 3.3): the flag is compiled in
  (it must be set when mjData is initialised) and toggled at run time.
- PhysX (``build_physx(world, hz, solver, position_iterations, velocity_iterations)``): PhysX 5 through
  SAPIEN 3 (``sapien.physx.PhysxCpuSystem``, no render system), one PxRigidDynamic per dynamic body and
  one PxRigidStatic per static one. Single-threaded on the calling thread: SAPIEN's scene config
  ``cpu_workers=0`` makes ``PxDefaultCpuDispatcherCreate(0)``, which runs every task inside
  simulate() on the caller (no worker thread is started; checked in ``settings["extra_threads"]``).
  Solver PGS or TGS (scene config ``enable_tgs``), ``position_iterations`` / ``velocity_iterations``
  per body (``set_body_config`` and each body, read back into ``settings["readback"]``); PGS 4/1 is
  PhysX's own default, TGS 10/1 SAPIEN's. Timestep 1/hz, no substeps. Mass and principal inertia
  warpbody's (centre of mass at the body origin); linear and angular damping 0 (PhysX's default
  angular damping is 0.05); other per-body and scene settings SAPIEN's defaults (PCM on, friction
  every iteration, bounce threshold 2 m/s, contact offset 0.01 m, rest offset 0, gyroscopic forces
  on, max angular velocity 100 rad/s, improved patch friction). Capsules and cylinders, which run
  along local x in PhysX, are turned by +90 deg about z; SAPIEN's cylinder is a convex mesh (PhysX
  has no cylinder primitive); planes (static bodies only) are PhysX half spaces x <= 0 turned onto n.
  Friction: PhysX combines a pair's coefficients by their average (PxCombineMode::eAVERAGE) and
  SAPIEN 3.0.3 does not expose the combine mode, so each body gets mu (static = dynamic = mu): the
  pair gets warpbody's sqrt(mu_a mu_b) exactly for equal coefficients, (mu_a + mu_b) / 2 otherwise
  (``settings["warning"]`` says so when a world mixes coefficients). Restitution likewise averaged.
  Sleeping off = every body's sleep threshold 0 (no kinetic energy is below it, so none sleeps);
  ``set_sleeping(True)`` restores SAPIEN's 0.005 (then a body sleeps after 0.4 s below it).
  Caveat: SAPIEN's step cannot be stripped down: its filter shader asks PhysX for contact reports of
  every touching pair (touch found / persists / lost, contact points, pre / post solver velocities)
  that its simulation callback copies out, and it copies every body's pose to its entity after each
  step. PhysX timings through SAPIEN are therefore an upper bound for PhysX itself.
"""

import math
import statistics
import time

import numpy as np

from warpbody import quat

__all__ = ["build_pybullet", "build_mujoco", "build_physx", "time_steps"]

_SQ = math.sqrt(0.5)
_TURN_Y_TO_Z_XYZW = (-_SQ, 0.0, 0.0, _SQ)  # -90 deg about x: local z -> y


def _q_axis_to(k, n):
    """Quaternion (x, y, z, w) turning the unit axis k (0: x, 2: z) onto the unit vector n."""
    n = np.asarray(n, dtype=np.float64)
    e = np.eye(3)[k]
    c = float(n[k])
    if c < -1.0 + 1e-9:  # opposite: half a turn about an axis square to k
        return np.append(np.eye(3)[2 if k == 0 else 0], 0.0)
    axis = np.cross(e, n)
    q = np.array([axis[0], axis[1], axis[2], 1.0 + c])
    return q / np.linalg.norm(q)


def _read_world(world):
    """Plain records of every live body of a warpbody world (never steps it)."""
    bodies = list(world.bodies)
    pos = world.get_positions()
    rot = world.get_rotations()
    recs = []
    for k, b in enumerate(bodies):
        recs.append(dict(shape=b.shape, mass=b.mass, inertia=np.asarray(b.inertia, dtype=np.float64),
                         pos=pos[k].astype(np.float64), rot=rot[k].astype(np.float64),
                         friction=b.friction, restitution=b.restitution,
                         lin_vel=np.asarray(b.linear_velocity, dtype=np.float64),
                         ang_vel=np.asarray(b.angular_velocity, dtype=np.float64)))
    return recs, np.asarray(world.gravity, dtype=np.float64)


def _shape_kind(shape):
    return type(shape).__name__  # Box, Sphere, Capsule, Cylinder, Cone, ConvexHull, Plane


# ----------------------------------------------------------------------------------------------
# pybullet
class PyBulletPeer:
    def __init__(self, world, hz=60, iterations=10, mix="match", maximal_coordinates=True):
        import pybullet as p

        self.p = p
        self.hz, self.iterations = hz, iterations
        self.cid = p.connect(p.DIRECT)
        c = self.cid
        recs, g = _read_world(world)
        p.setGravity(*g.tolist(), physicsClientId=c)
        p.setPhysicsEngineParameter(fixedTimeStep=1.0 / hz, numSolverIterations=iterations,
                                    numSubSteps=0, physicsClientId=c)
        mixf = math.sqrt if mix == "match" else (lambda x: x)
        self.ids, self.all_ids = [], []  # dynamic bodies; every body in slot order
        for r in recs:
            bid = self._create(r, maximal_coordinates)
            p.changeDynamics(bid, -1, lateralFriction=mixf(r["friction"]),
                             restitution=mixf(r["restitution"]), linearDamping=0.0,
                             angularDamping=0.0, physicsClientId=c)
            if r["mass"] > 0:
                # pybullet 3.2.7 zeroes a maximal-coordinate body's mass when localInertiaDiagonal
                # is changed alone: pass the mass in the same call
                p.changeDynamics(bid, -1, mass=r["mass"], localInertiaDiagonal=r["inertia"].tolist(),
                                 physicsClientId=c)
                if abs(p.getDynamicsInfo(bid, -1, physicsClientId=c)[0] - r["mass"]) > 1e-9:
                    raise RuntimeError("pybullet lost the mass of a body")
                if np.any(r["lin_vel"]) or np.any(r["ang_vel"]):
                    p.resetBaseVelocity(bid, r["lin_vel"].tolist(), r["ang_vel"].tolist(),
                                        physicsClientId=c)
                self.ids.append(bid)
            self.all_ids.append(bid)
        self.settings = dict(engine="pybullet " + _pybullet_version(), hz=hz, iterations=iterations,
                             sub_steps=0, damping=0.0, friction_mix=mix,
                             bodies="maximal coordinates (btRigidBody)" if maximal_coordinates
                             else "btMultiBody", sleeping=False)
        self.set_sleeping(False)

    def _create(self, r, maximal):
        p, c, s = self.p, self.cid, r["shape"]
        kind = _shape_kind(s)
        pos, rot = r["pos"], r["rot"]
        frame = (0.0, 0.0, 0.0, 1.0)
        if kind == "Box":
            col = p.createCollisionShape(p.GEOM_BOX, halfExtents=list(s.half_extents), physicsClientId=c)
        elif kind == "Sphere":
            col = p.createCollisionShape(p.GEOM_SPHERE, radius=s.radius, physicsClientId=c)
        elif kind in ("Capsule", "Cylinder"):
            geom = p.GEOM_CAPSULE if kind == "Capsule" else p.GEOM_CYLINDER
            frame = _TURN_Y_TO_Z_XYZW
            col = p.createCollisionShape(geom, radius=s.radius, height=2.0 * s.half_height,
                                         collisionFrameOrientation=frame, physicsClientId=c)
        elif kind == "ConvexHull":  # btConvexHullShape of the vertices, in warpbody's body frame
            col = p.createCollisionShape(p.GEOM_MESH, vertices=np.asarray(s.vertices).tolist(), physicsClientId=c)
        elif kind == "TriangleMesh":  # static: with indices pybullet makes a btBvhTriangleMeshShape
            col = p.createCollisionShape(p.GEOM_MESH, vertices=np.asarray(s.vertices).tolist(),
                                         indices=np.asarray(s.triangles).reshape(-1).tolist(), physicsClientId=c)
        elif kind == "Plane":  # n.x <= offset in the body frame; pybullet's plane has constant 0
            n = np.asarray(s.normal)
            col = p.createCollisionShape(p.GEOM_PLANE, planeNormal=n.tolist(), physicsClientId=c)
            pos = pos + quat.rotate(rot, s.offset * n)
        else:
            raise TypeError(f"no pybullet replica for {s!r}")
        return p.createMultiBody(baseMass=r["mass"], baseCollisionShapeIndex=col,
                                 basePosition=pos.tolist(), baseOrientation=rot.tolist(),
                                 useMaximalCoordinates=maximal, physicsClientId=c)

    def step(self):
        self.p.stepSimulation(physicsClientId=self.cid)

    def positions(self):
        g = self.p.getBasePositionAndOrientation
        return np.array([g(b, physicsClientId=self.cid)[0] for b in self.ids], dtype=np.float64).reshape(-1, 3)

    def rotations(self):
        g = self.p.getBasePositionAndOrientation
        return np.array([g(b, physicsClientId=self.cid)[1] for b in self.ids], dtype=np.float64).reshape(-1, 4)

    def set_sleeping(self, enabled):
        p = self.p
        state = p.ACTIVATION_STATE_ENABLE_SLEEPING if enabled else p.ACTIVATION_STATE_DISABLE_SLEEPING
        for b in self.ids:
            p.changeDynamics(b, -1, activationState=state, physicsClientId=self.cid)
        self.settings["sleeping"] = bool(enabled)
        return True

    def nudge(self, index, velocity):
        p, b = self.p, self.ids[index]
        p.changeDynamics(b, -1, activationState=p.ACTIVATION_STATE_WAKE_UP, physicsClientId=self.cid)
        p.resetBaseVelocity(b, linearVelocity=list(map(float, velocity)), physicsClientId=self.cid)

    def close(self):
        if self.cid is not None:
            self.p.disconnect(physicsClientId=self.cid)
            self.cid = None


def _pybullet_version():
    try:
        from importlib.metadata import version

        return version("pybullet")
    except Exception:  # pragma: no cover
        return "?"


def build_pybullet(world, hz=60, iterations=10, mix="match", maximal_coordinates=True):
    """The warpbody world replicated in pybullet (p.DIRECT); see the module docstring."""
    return PyBulletPeer(world, hz, iterations, mix=mix, maximal_coordinates=maximal_coordinates)


# ----------------------------------------------------------------------------------------------
# MuJoCo
def _f(v):
    return " ".join(f"{float(x):.9g}" for x in np.atleast_1d(v))


def _wxyz(q):
    return np.array([q[3], q[0], q[1], q[2]])


def _geom_xml(shape, friction, pos=None, quat_xyzw=None):
    """A <geom> for ``shape``; pos/quat (x, y, z, w) place it in its parent frame."""
    kind = _shape_kind(shape)
    q = np.array([0.0, 0.0, 0.0, 1.0]) if quat_xyzw is None else np.asarray(quat_xyzw, dtype=np.float64)
    pos = np.zeros(3) if pos is None else np.asarray(pos, dtype=np.float64)
    if kind == "Box":
        attrs = f'type="box" size="{_f(shape.half_extents)}"'
    elif kind == "Sphere":
        attrs = f'type="sphere" size="{_f(shape.radius)}"'
    elif kind in ("Capsule", "Cylinder"):
        attrs = f'type="{kind.lower()}" size="{_f([shape.radius, shape.half_height])}"'
        q = quat.mul(q, _TURN_Y_TO_Z_XYZW)
    elif kind == "Plane":
        n = np.asarray(shape.normal)
        pos = pos + quat.rotate(q, shape.offset * n)
        q = quat.mul(q, _q_axis_to(2, n))
        attrs = 'type="plane" size="0 0 1"'
    else:
        raise TypeError(f"no MuJoCo replica for {shape!r}")
    return (f'<geom {attrs} pos="{_f(pos)}" quat="{_f(_wxyz(q))}" '
            f'friction="{_f([friction, 0.005, 0.0001])}"/>')


class MuJoCoPeer:
    def __init__(self, world, hz=60, iterations=10, cone="pyramidal"):
        import mujoco

        self._mj = mujoco
        self.hz, self.iterations = hz, iterations
        recs, g = _read_world(world)
        statics, dyn = [], []
        for r in recs:
            if r["mass"] > 0:
                dyn.append(r)
            else:
                statics.append(_geom_xml(r["shape"], r["friction"], r["pos"], r["rot"]))
        self._sleep_bit = int(getattr(getattr(mujoco, "mjtEnableBit", None), "mjENBL_SLEEP", 0))
        flag = '<flag sleep="enable"/>' if self._sleep_bit else ""
        bodies = []
        for k, r in enumerate(dyn):
            inertia = np.maximum(r["inertia"], 1e-12)
            bodies.append(
                f'<body name="b{k}" pos="{_f(r["pos"])}" quat="{_f(_wxyz(r["rot"]))}"><freejoint/>'
                f'<inertial pos="0 0 0" mass="{r["mass"]:.9g}" diaginertia="{_f(inertia)}"/>'
                + _geom_xml(r["shape"], r["friction"]) + "</body>")
        mem_mb = 64 + len(dyn) // 4  # contacts + Newton's dense-ish workspace grow with the body count
        self.xml = (
            f'<mujoco model="warpbody_peer"><size memory="{mem_mb}M"/>'
            f'<option timestep="{1.0 / hz:.12g}" gravity="{_f(g)}" solver="Newton" '
            f'iterations="{iterations}" cone="{cone}">{flag}</option>'
            "<worldbody>" + "".join(statics) + "".join(bodies) + "</worldbody></mujoco>")
        self.model = mujoco.MjModel.from_xml_string(self.xml)
        self.data = mujoco.MjData(self.model)
        m = self.model
        jnt = m.body_jntadr[1:1 + len(dyn)]
        self._qpos = m.jnt_qposadr[jnt]
        self._dof = m.jnt_dofadr[jnt]
        qa = self._qpos[:, None] + np.arange(3)[None, :]
        self._pos_idx, self._quat_idx = qa, self._qpos[:, None] + 3 + np.arange(4)[None, :]
        for k, r in enumerate(dyn):  # free joint: linear velocity world frame, angular body frame
            if np.any(r["lin_vel"]) or np.any(r["ang_vel"]):
                self.data.qvel[self._dof[k]:self._dof[k] + 3] = r["lin_vel"]
                self.data.qvel[self._dof[k] + 3:self._dof[k] + 6] = quat.rotate(
                    quat.conj(r["rot"]), r["ang_vel"])
        self.settings = dict(engine="MuJoCo " + mujoco.__version__, hz=hz, iterations=iterations,
                             solver="Newton", cone=cone, condim=3, integrator="Euler",
                             restitution="ignored (MuJoCo has no restitution coefficient)",
                             sleeping=False)
        if any(r["restitution"] > 0 for r in recs):
            self.settings["warning"] = "some bodies have restitution > 0: MuJoCo replica ignores it"
        self.set_sleeping(False)

    def step(self):
        self._mj.mj_step(self.model, self.data)

    def positions(self):
        return self.data.qpos[self._pos_idx].copy()

    def rotations(self):
        q = self.data.qpos[self._quat_idx]
        return np.concatenate([q[:, 1:], q[:, :1]], axis=1)

    def set_sleeping(self, enabled):
        if not self._sleep_bit:
            return False
        if enabled:
            self.model.opt.enableflags |= self._sleep_bit
        else:  # disabling wakes every sleeping tree
            self.model.opt.enableflags &= ~self._sleep_bit
        self.settings["sleeping"] = bool(enabled)
        return True

    def nudge(self, index, velocity):
        d = self._dof[index]
        self.data.qvel[d:d + 3] = np.asarray(velocity, dtype=np.float64)  # a moving tree wakes

    def close(self):
        self.model = self.data = None


def build_mujoco(world, hz=60, iterations=10, cone="pyramidal"):
    """The warpbody world replicated in MuJoCo (an MJCF string); see the module docstring."""
    return MuJoCoPeer(world, hz, iterations, cone=cone)


# ----------------------------------------------------------------------------------------------
# PhysX (PhysX 5 through SAPIEN 3)
_TURN_Y_TO_X_WXYZ = (_SQ, 0.0, 0.0, _SQ)  # +90 deg about z: PhysX's capsule / cylinder axis x -> y
_SAPIEN_SLEEP_THRESHOLD = 0.005  # SAPIEN's (and PhysX's, 5e-5 x speed scale²) default [m²/s²]


def _import_sapien():
    import warnings

    with warnings.catch_warnings():  # its renderer's "no system libvulkan": no renderer is made here
        warnings.simplefilter("ignore")
        import sapien
        import sapien.physx
    return sapien, sapien.physx


def _thread_count():
    try:
        import os

        return len(os.listdir("/proc/self/task"))
    except OSError:  # not Linux
        return None


class PhysXPeer:
    def __init__(self, world, hz=60, solver="pgs", position_iterations=4, velocity_iterations=1):
        sapien, px = _import_sapien()
        solver = str(solver).lower()
        if solver not in ("pgs", "tgs"):
            raise ValueError(f"solver must be 'pgs' or 'tgs', not {solver!r}")
        self._sapien, self._px = sapien, px
        self.hz, self.solver = hz, solver
        recs, g = _read_world(world)
        # SAPIEN reads process-wide defaults when a system / body is made: set every field each time
        px.set_scene_config(gravity=g.astype(np.float32), bounce_threshold=2.0, enable_pcm=True,
                            enable_tgs=solver == "tgs", enable_ccd=False,
                            enable_enhanced_determinism=False, enable_friction_every_iteration=True,
                            cpu_workers=0)
        px.set_body_config(solver_position_iterations=int(position_iterations),
                           solver_velocity_iterations=int(velocity_iterations), sleep_threshold=0.0)
        threads0 = _thread_count()
        self.system = px.PhysxCpuSystem()
        extra_threads = None if threads0 is None else _thread_count() - threads0
        self.system.timestep = 1.0 / hz
        self.scene = sapien.Scene([self.system])  # PhysX only: no render system
        materials = {}
        self.bodies, self.statics = [], []  # dynamic components in slot order; static ones
        for r in recs:
            key = (float(r["friction"]), float(r["restitution"]))
            if key not in materials:
                materials[key] = px.PhysxMaterial(key[0], key[0], key[1])
            self._create(r, materials[key])
        # one pack() per read: the system's bodies in its own (set) order, mapped once to slot order
        where = {c.entity.global_id: k for k, c in enumerate(self.system.get_rigid_dynamic_components())}
        self._order = np.array([where[c.entity.global_id] for c in self.bodies], dtype=np.int64)
        b0 = self.bodies[0] if self.bodies else None
        cfg = self.system.config
        self.settings = dict(
            engine=f"PhysX {px.version()} via SAPIEN {sapien.__version__}", sapien=sapien.__version__,
            hz=hz, sub_steps=0, solver=solver.upper(), position_iterations=int(position_iterations),
            velocity_iterations=int(velocity_iterations),
            threads="calling thread only (scene config cpu_workers=0: PxDefaultCpuDispatcherCreate(0))",
            extra_threads=extra_threads, damping=0.0,
            friction_combine="average (PhysX default; SAPIEN 3.0.3 exposes no combine mode): "
                             "= warpbody's sqrt(mu_a mu_b) for equal coefficients",
            restitution_combine="average", bodies="PxRigidDynamic / PxRigidStatic", sleeping=False,
            scene=dict(pcm=cfg.enable_pcm, friction_every_iteration=cfg.enable_friction_every_iteration,
                       bounce_threshold=cfg.bounce_threshold, ccd=cfg.enable_ccd),
            readback=dict(enable_tgs=bool(cfg.enable_tgs), timestep=self.system.timestep,
                          gravity=[float(x) for x in cfg.gravity],
                          position_iterations=None if b0 is None else b0.solver_position_iterations,
                          velocity_iterations=None if b0 is None else b0.solver_velocity_iterations,
                          linear_damping=None if b0 is None else b0.linear_damping,
                          angular_damping=None if b0 is None else b0.angular_damping,
                          max_angular_velocity=None if b0 is None else b0.max_angular_velocity),
            caveat="SAPIEN's step also collects per-pair contact reports and copies every pose to its "
                   "entity (cannot be turned off): PhysX timings through SAPIEN are an upper bound")
        if len({k[0] for k in materials}) > 1:
            self.settings["warning"] = ("the world mixes friction coefficients: PhysX averages a pair's, "
                                        "warpbody takes sqrt(mu_a mu_b)")
        if len({k[1] for k in materials}) > 1:
            self.settings["restitution_warning"] = "mixed restitution: PhysX averages, warpbody takes the max"
        self.set_sleeping(False)

    def _create(self, r, mat):
        sapien, px, s = self._sapien, self._px, r["shape"]
        kind = _shape_kind(s)
        local = None  # the shape's pose in the body frame (SAPIEN: set before attaching)
        if kind == "Box":
            shape = px.PhysxCollisionShapeBox(np.asarray(s.half_extents, dtype=np.float32), mat)
        elif kind == "Sphere":
            shape = px.PhysxCollisionShapeSphere(float(s.radius), mat)
        elif kind in ("Capsule", "Cylinder"):
            make = px.PhysxCollisionShapeCapsule if kind == "Capsule" else px.PhysxCollisionShapeCylinder
            shape = make(float(s.radius), float(s.half_height), mat)
            local = sapien.Pose([0.0, 0.0, 0.0], list(_TURN_Y_TO_X_WXYZ))
        elif kind == "Plane":  # n.x <= offset in the body frame; PhysX's plane is x <= 0
            if r["mass"] > 0:
                raise TypeError("PhysX planes must be static")
            n = np.asarray(s.normal, dtype=np.float64)
            shape = px.PhysxCollisionShapePlane(mat)
            local = sapien.Pose((s.offset * n).astype(np.float32), _wxyz(_q_axis_to(0, n)).astype(np.float32))
        else:
            raise TypeError(f"no PhysX replica for {s!r}")
        if local is not None:
            shape.local_pose = local
        if r["mass"] > 0:
            body = px.PhysxRigidDynamicComponent()
            body.attach(shape)
            # warpbody's mass and principal moments about the body origin (after attach, which
            # would otherwise recompute them from the shape's density)
            body.mass = float(r["mass"])
            body.inertia = r["inertia"].astype(np.float32)
            body.cmass_local_pose = sapien.Pose()
            body.linear_damping = 0.0
            body.angular_damping = 0.0
        else:
            body = px.PhysxRigidStaticComponent()
            body.attach(shape)
        entity = sapien.Entity()
        entity.add_component(body)
        entity.set_pose(sapien.Pose(r["pos"].astype(np.float32), _wxyz(r["rot"]).astype(np.float32)))
        self.scene.add_entity(entity)
        if r["mass"] > 0:
            if np.any(r["lin_vel"]) or np.any(r["ang_vel"]):  # both world frame, as warpbody's
                body.linear_velocity = r["lin_vel"].astype(np.float32)
                body.angular_velocity = r["ang_vel"].astype(np.float32)
            self.bodies.append(body)
        else:
            self.statics.append(body)

    def step(self):
        self.system.step()

    def _state(self):
        """(n, 13) float32 rows q (w, x, y, z), p, v, omega of the dynamic bodies in slot order."""
        raw = np.frombuffer(self.system.pack(), dtype=np.float32)
        return raw.reshape(-1, 13)[self._order]

    def positions(self):
        return self._state()[:, 4:7].astype(np.float64)

    def rotations(self):
        return self._state()[:, [1, 2, 3, 0]].astype(np.float64)

    def set_sleeping(self, enabled):
        # threshold 0: the kinetic energy is never below it, so the wake counter is reset every step
        threshold = _SAPIEN_SLEEP_THRESHOLD if enabled else 0.0
        for b in self.bodies:
            b.sleep_threshold = threshold
            if not enabled:
                b.wake_up()
        self.settings["sleeping"] = bool(enabled)
        return True

    def sleeping_count(self):
        return sum(b.is_sleeping for b in self.bodies)

    def nudge(self, index, velocity):
        b = self.bodies[index]
        b.wake_up()
        b.linear_velocity = np.asarray(velocity, dtype=np.float32)

    def close(self):
        self.bodies, self.statics = [], []
        self.scene = self.system = None


def build_physx(world, hz=60, solver="pgs", position_iterations=4, velocity_iterations=1):
    """The warpbody world replicated in PhysX 5 through SAPIEN 3 (single-threaded); see the module
    docstring."""
    return PhysXPeer(world, hz, solver, position_iterations, velocity_iterations)


# ----------------------------------------------------------------------------------------------
def time_steps(sim, n_steps, warmup=10, chunks=5):
    """(median ms per step, [ms per step of each chunk]) over ``chunks`` chunks of n_steps/chunks
    steps, after ``warmup`` untimed steps."""
    for _ in range(warmup):
        sim.step()
    per = max(1, n_steps // chunks)
    times = []
    for _ in range(chunks):
        t0 = time.perf_counter()
        for _ in range(per):
            sim.step()
        times.append((time.perf_counter() - t0) * 1e3 / per)
    return statistics.median(times), times


def _drift_run(sim, n_steps):
    p0 = sim.positions()
    worst = 0.0
    for _ in range(n_steps):
        sim.step()
        worst = max(worst, float(np.max(np.linalg.norm(sim.positions() - p0, axis=1))))
    final = float(np.max(np.linalg.norm(sim.positions() - p0, axis=1)))
    return worst, final


if __name__ == "__main__":
    import warpbody
    from warpbody import scenes

    hz, it = 60, 10
    w = warpbody.World()
    scene = scenes.tower(w, 10)
    print(f"tower of 10, {hz} Hz, {it} iterations, 600 steps (10 s), damping 0, sleeping disabled")
    for name, build in (("pybullet", build_pybullet), ("mujoco", build_mujoco),
                        ("physx_pgs", lambda w_, h_, i_: build_physx(w_, h_, "pgs", 4, 1)),
                        ("physx_tgs", lambda w_, h_, i_: build_physx(w_, h_, "tgs", 10, 1))):
        sim = build(w, hz, it)
        print(f"  {name}: {sim.settings}")
        assert np.allclose(sim.positions(), scene.initial_positions)
        worst, final = _drift_run(sim, 600)
        sim.close()
        sim = build(w, hz, it)
        ms, chunks = time_steps(sim, 600)
        sim.close()
        print(f"  {name:8s} max drift {worst * 100:8.2f} cm (final {final * 100:8.2f} cm)  "
              f"{ms:.4f} ms/step  chunks {[round(c, 4) for c in chunks]}")

    w = warpbody.World()
    scenes.pile(w, 1000)
    print(f"pile of 1000, {hz} Hz, {it} iterations, 120 steps after 10 warm-up")
    for name, build in (
        ("pybullet", build_pybullet),
        ("pybullet btMultiBody", lambda w_, h_, i_: build_pybullet(w_, h_, i_, maximal_coordinates=False)),
        ("mujoco", build_mujoco),
        ("physx PGS 4/1", lambda w_, h_, i_: build_physx(w_, h_, "pgs", 4, 1)),
        ("physx TGS 10/1", lambda w_, h_, i_: build_physx(w_, h_, "tgs", 10, 1)),
    ):
        sim = build(w, hz, it)
        ms, chunks = time_steps(sim, 120)
        print(f"  {name:20s} {ms:.2f} ms/step  chunks {[round(c, 2) for c in chunks]}")
        sim.close()
