"""Independent numpy references the tests compare warpbody against (quaternions x, y, z, w).

Deliberately not warpbody.quat: a test should not check the engine with the engine's own code."""

import numpy as np


def rotation_matrix(q):
    x, y, z, w = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def slerp(q0, q1, t):
    """Shortest-arc spherical interpolation; normalised lerp for nearly equal rotations."""
    q0, q1 = np.asarray(q0, np.float64), np.asarray(q1, np.float64)
    d = float(np.dot(q0, q1))
    if d < 0:
        q1, d = -q1, -d
    if d > 0.9995:
        r = q0 + t * (q1 - q0)
        return r / np.linalg.norm(r)
    th = np.arccos(d)
    return (np.sin((1 - t) * th) * q0 + np.sin(t * th) * q1) / np.sin(th)


def rotate(q, v):
    """v rotated by q (q may carry leading axes)."""
    q = np.asarray(q, dtype=np.float64)
    u, w = q[..., :3], q[..., 3:4]
    return v + 2.0 * np.cross(u, np.cross(u, v) + w * v)


def quat_mul(p, q):
    x1, y1, z1, w1 = p
    x2, y2, z2, w2 = q
    return np.array([w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2, w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
                     w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2, w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2])


def random_quat(rng):
    q = rng.normal(size=4)
    return q / np.linalg.norm(q)


def solid_inertia(shape, m):
    """Principal inertia of a uniform solid (closed forms; capsule = cylinder + two hemispheres
    whose centres of mass sit 3r/8 beyond the segment's ends)."""
    if type(shape).__name__ == "Box":
        x, y, z = shape.half_extents
        return m / 3.0 * np.array([y * y + z * z, x * x + z * z, x * x + y * y])
    if type(shape).__name__ == "Sphere":
        return np.full(3, 0.4 * m * shape.radius**2)
    r, h = shape.radius, shape.half_height
    if type(shape).__name__ == "Cylinder":
        side = m * (3 * r * r + 4 * h * h) / 12
        return np.array([side, m * r * r / 2, side])
    vc, vs = np.pi * r * r * 2 * h, 4 / 3 * np.pi * r**3
    mc, ms = m * vc / (vc + vs), m * vs / (vc + vs)
    axial = mc * r * r / 2 + ms * 0.4 * r * r
    # each hemisphere about its own centre of mass: (2/5 - 9/64) m r², then moved h + 3r/8 out
    side = mc * (3 * r * r + 4 * h * h) / 12 + ms * ((0.4 - 9 / 64) * r * r + (h + 3 * r / 8) ** 2)
    return np.array([side, axial, side])


def hull_sdf(vertices, faces, p):
    """Exact signed distance of points p ((3,) or (n, 3)) to the convex polyhedron with these
    vertices and faces (vertex cycles, counter-clockwise seen from outside): inside, the nearest
    face plane; outside, the nearest point of the nearest face polygon."""
    v = np.asarray(vertices, dtype=np.float64)
    p = np.asarray(p, dtype=np.float64)
    flat = p.reshape(-1, 3)
    heights, dists = [], []
    for f in faces:
        q = v[list(f)]
        n = np.cross(q[1] - q[0], q[2] - q[0])
        n /= np.linalg.norm(n)
        h = flat @ n - n @ q[0]
        x = flat - h[:, None] * n
        inside = np.ones(len(flat), bool)
        edge = np.full(len(flat), np.inf)
        for k in range(len(q)):
            a, b = q[k], q[(k + 1) % len(q)]
            inside &= np.cross(b - a, x - a) @ n >= 0.0
            t = np.clip((flat - a) @ (b - a) / ((b - a) @ (b - a)), 0.0, 1.0)
            edge = np.minimum(edge, np.linalg.norm(flat - (a + t[:, None] * (b - a)), axis=1))
        heights.append(h)
        dists.append(np.where(inside, np.abs(h), edge))
    heights, dists = np.stack(heights, 1), np.stack(dists, 1)
    out = np.where(heights.max(1) <= 0.0, heights.max(1), dists.min(1))
    return out.reshape(p.shape[:-1]) if p.ndim > 1 else float(out[0])


def snapshot_checksum(entries):
    """The snapshot file format's checksum (warpbody/snapshot.py), written again: BLAKE2b-256 over
    every entry but "checksum", sorted by name, each as name|dtype|shape| then its bytes. Tests that
    forge an older file re-sign it with this."""
    import hashlib

    h = hashlib.blake2b(digest_size=32)
    for name in sorted(n for n in entries if n != "checksum"):
        x = np.ascontiguousarray(entries[name])
        h.update(f"{name}|{x.dtype.str}|{x.shape}|".encode())
        h.update(x.tobytes())
    return np.frombuffer(h.digest(), np.uint8)
