"""Device code of warpbody: Warp kernels and the ``@wp.func`` helpers they share, nothing else.

One module per pipeline stage; the host code that launches a stage lives in the ``warpbody``
module of the same name (``step`` is launched by ``warpbody/pipeline.py``):

- ``common``            shape encoding, bounding radius and world AABB, quaternion and inertia
                        helpers, per-thread blocks over device counts, pair look-up
- ``bodies``            batch scatter of body state, impulses and forces
- ``step``              the captured step's control flags (step guard, find contacts again)
- ``broadphase``        the awake list, swept AABBs, tree queries with a dirty list, pair rows
- ``narrowphase/``      manifolds of up to 4 points for every shape pair (a package: constants,
                        geometry, support, manifold, gjk, pairs, and dispatch with the pair table
                        and the kernels), manifold reuse
- ``contact_solver``    16-lane batches of manifolds: warm start, solve, relax, restitution
- ``constraint_graph``  parallel coloring of contacts, colors kept across steps, batches
- ``joints``            the 6-DOF constraint rows: solve, relax, position projection
- ``integrate``         velocity and position integration, interpolation for rendering
- ``island``            sleep timers, union-find islands, sleeping and waking
- ``raycast``           closest-hit and all-hits ray casts (grid and trees)
- ``debug_draw``        Bullet's debug lines: wireframes, AABBs, contacts, frames, joints
- ``render``            the rasterizer: tessellation, depth keys, shading, debug lines on top
"""
