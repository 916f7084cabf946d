"""Host side of the narrowphase stage (the kernels/narrowphase/ package): the launch, and a one-off query."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import warp as wp

from .launch import grid_threads
from .log import init_warp

from . import validation as _v
from .hulls import pack
from .kernels import narrowphase as k
from .kernels.hulls import HullArrays
from .errors import InvalidArgumentError
from .shapes import COMPOUND, HULL, MESH, check_shape

if TYPE_CHECKING:
    from .bodies import BodyStorage
    from .contacts import ContactBuffers

MAX_MANIFOLD_POINTS = int(k.MAX_MANIFOLD_POINTS)  # contact slots per pair


def reuse_manifolds(bodies: BodyStorage, contacts: ContactBuffers) -> None:
    """Touching pairs that barely moved relative to each other keep last step's manifold (see
    kernels/narrowphase/dispatch.reuse_manifolds); marks them in ``contacts.manifold_cached``."""
    threads = grid_threads(contacts.device, contacts.capacity)
    wp.launch(
        k.reuse_manifolds, dim=threads,
        inputs=[threads, contacts.pair_count, contacts.pairs, contacts.pair_children,
                contacts.prev_row_offset, contacts.prev_row_count, contacts.prev_pairs, contacts.prev_pair_children,
                contacts.prev_point_count,
                contacts.prev_normal_body, contacts.prev_normal_local, contacts.prev_reference_position,
                contacts.prev_reference_rotation, contacts.prev_reference_gap, contacts.prev_feature,
                contacts.prev_local_a, contacts.prev_local_b, contacts.pair_margin,
                bodies.position, bodies.rotation, bodies.shape_type, bodies.shape_params, bodies.hulls.arrays],
        outputs=[contacts.manifold_previous, contacts.manifold_cached, contacts.manifold_reference_position,
                 contacts.manifold_reference_rotation, contacts.manifold_reference_gap,
                 contacts.manifold_point_count, contacts.manifold_normal, contacts.contact_point_a,
                 contacts.contact_point_b, contacts.contact_separation, contacts.contact_feature],
        device=contacts.device,
    )


def launch_narrowphase(bodies: BodyStorage, contacts: ContactBuffers) -> None:
    """The step's narrowphase: manifolds for the first ``contacts.pair_count[0]`` pairs of the contact
    buffers ``contacts`` from the bodies ``bodies``, skipping those reuse_manifolds kept
    (``contacts.manifold_cached``)."""
    launch_pairs(contacts.pair_count, contacts.pairs, contacts.pair_margin, bodies.position, bodies.rotation,
                 bodies.shape_type, bodies.shape_params, bodies.hulls.arrays, contacts.manifold_point_count,
                 contacts.manifold_normal, contacts.contact_point_a, contacts.contact_point_b,
                 contacts.contact_separation, contacts.contact_feature, contacts.manifold_cached,
                 contacts.manifold_reference_gap, contacts.pair_children, bodies.hulls.triangle_arrays)


def launch_pairs(pair_count: wp.array, pairs: wp.array, pair_margin: wp.array, body_position: wp.array,
                 body_rotation: wp.array, body_shape_type: wp.array, body_shape_params: wp.array,
                 hulls: HullArrays, manifold_point_count: wp.array, manifold_normal: wp.array, contact_point_a: wp.array,
                 contact_point_b: wp.array, contact_separation: wp.array, contact_feature: wp.array,
                 manifold_cached: wp.array | None = None, manifold_reference_gap: wp.array | None = None,
                 pair_children: wp.array | None = None, triangles: HullArrays | None = None) -> None:
    """The narrowphase kernel on loose arrays (``collide`` and tests use it without a world):
    manifolds for the first ``pair_count[0]`` pairs; the launch covers the whole pair buffer (so it
    can be captured in a graph while the count lives on the device).

    Per-pair outputs are indexed by pair, per-point outputs by ``pair * 4 + k``; see
    kernels/narrowphase/__init__.py for the conventions. Pairs flagged in ``manifold_cached`` (from
    reuse_manifolds) are skipped; without it every pair is computed. ``pair_children`` (a compound's pairs:
    which child of each body) defaults to (0, 0), each body's own shape; ``triangles`` (the triangle
    meshes' flat hulls, warpbody/hulls.py) to none.
    """
    if manifold_cached is None:
        manifold_cached = wp.zeros(pairs.shape[0], dtype=int, device=pairs.device)
    if triangles is None:
        triangles = pack([], pairs.device)
    if pair_children is None:
        pair_children = wp.zeros(pairs.shape[0], dtype=wp.vec2i, device=pairs.device)
    if manifold_reference_gap is None:
        manifold_reference_gap = wp.zeros(pairs.shape[0], dtype=float, device=pairs.device)
    threads = grid_threads(pairs.device, pairs.shape[0])
    wp.launch(
        k.narrowphase,
        dim=threads,
        inputs=[
            threads, pair_count, pairs, pair_children, pair_margin, manifold_cached,
            body_position, body_rotation, body_shape_type, body_shape_params, hulls, triangles,
        ],
        outputs=[
            manifold_reference_gap, manifold_point_count, manifold_normal, contact_point_a, contact_point_b,
            contact_separation, contact_feature,
        ],
        device=pairs.device,
    )


@dataclass(frozen=True)
class ContactManifold:
    """Contacts between two shapes: one world normal from a to b and k points, where
    ``points_b[i] - points_a[i] == separations[i] * normal`` (negative separation = penetration)."""

    normal: np.ndarray  # (3,)
    points_a: np.ndarray  # (k, 3) on a's surface
    points_b: np.ndarray  # (k, 3) on b's surface
    separations: np.ndarray  # (k,) [m]
    features: np.ndarray  # (k,) feature-pair ids, stable while the same features touch

    def __len__(self):
        """k, the number of points."""
        return len(self.separations)


def collide(shape_a, position_a, rotation_a, shape_b, position_b, rotation_b, margin=0.0):
    """Contact manifold between two shapes at the given poses (like Bullet's contactPairTest).

    Returns a ContactManifold(normal (3,), points_a (k,3), points_b (k,3), separations (k,),
    features (k,)) numpy dataclass; k = 0 when farther apart than margin. The normal points from
    a to b; positions are world [m], rotations (x, y, z, w); margin [m] >= 0 is the speculative
    distance: points with separation < margin are reported.
    """
    for s, name in ((shape_a, "shape_a"), (shape_b, "shape_b")):
        check_shape(s, name)
        if s.type_id in (COMPOUND, MESH):
            raise InvalidArgumentError(f"collide takes convex shapes: {name} is a wb.{type(s).__name__}, whose "
                                       "children (a compound's local_children, a mesh's triangles) each have a manifold")
    pos = np.stack([_v.vec3(position_a, "position_a"), _v.vec3(position_b, "position_b")])
    rot = np.stack([_v.quat(rotation_a, "rotation_a"), _v.quat(rotation_b, "rotation_b")])
    margin = _v.non_negative(margin, "margin")
    init_warp("cpu")
    device = "cpu"
    f32 = np.float32
    params = np.stack([shape_a.params(), shape_b.params()])
    hulls = []
    for k_, s in enumerate((shape_a, shape_b)):
        if s.type_id == HULL:
            if s not in hulls:
                hulls.append(s)
            params[k_, 3] = hulls.index(s)
    outputs = dict(
        manifold_point_count=wp.zeros(1, dtype=int, device=device),
        manifold_normal=wp.zeros(1, dtype=wp.vec3, device=device),
        contact_point_a=wp.zeros(MAX_MANIFOLD_POINTS, dtype=wp.vec3, device=device),
        contact_point_b=wp.zeros(MAX_MANIFOLD_POINTS, dtype=wp.vec3, device=device),
        contact_separation=wp.zeros(MAX_MANIFOLD_POINTS, dtype=float, device=device),
        contact_feature=wp.zeros(MAX_MANIFOLD_POINTS, dtype=int, device=device),
    )
    launch_pairs(
        wp.array([1], dtype=int, device=device),
        wp.array(np.array([[0, 1]], dtype=np.int32), dtype=wp.vec2i, device=device),
        wp.array([margin], dtype=float, device=device),
        wp.array(pos.astype(f32), dtype=wp.vec3, device=device),
        wp.array(rot.astype(f32), dtype=wp.quat, device=device),
        wp.array(np.array([shape_a.type_id, shape_b.type_id], dtype=np.int32), dtype=int, device=device),
        wp.array(params.astype(f32), dtype=wp.vec4, device=device),
        pack(hulls, device),
        **outputs,
    )
    count = int(outputs["manifold_point_count"].numpy()[0])
    return ContactManifold(
        normal=outputs["manifold_normal"].numpy()[0].astype(np.float64),
        points_a=outputs["contact_point_a"].numpy()[:count].astype(np.float64),
        points_b=outputs["contact_point_b"].numpy()[:count].astype(np.float64),
        separations=outputs["contact_separation"].numpy()[:count].astype(np.float64),
        features=outputs["contact_feature"].numpy()[:count].astype(np.int64),
    )
