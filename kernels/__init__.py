"""Device code of warpbody: Warp kernels and the ``@wp.func`` helpers they share, nothing else.

One module per pipeline stage; the host code that launches a stage lives in the ``warpbody``
module of the same name:

- ``common``      shape encoding, quaternion and inertia helpers
- ``bodies``      batch scatter of body state, impulses and forces
- ``integrate``   velocity and position integration, interpolation for rendering
"""
