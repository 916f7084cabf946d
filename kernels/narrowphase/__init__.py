"""Narrowphase: a contact manifold for every candidate pair, one thread per pair.

Each pair is put in canonical order (lower shape type first: box, sphere, capsule, cylinder, plane),
collided there, and flipped back so that the output is relative to the pair's own (a, b). All
geometry is computed relative to body a's position, so float32 keeps its precision far from the
world origin. Spheres and capsules are handled as their core (a point, a segment) plus a radius.

A manifold is one normal n (from a to b) and up to four points with
point_b - point_a = separation * n exactly; point_b lies on b's surface and point_a on a's (to
within the feature tolerance when a slightly tilted feature is clipped). Only points with
separation < margin are emitted; more than four candidates are reduced to the deepest one plus
the three that span the largest area.

Methods, and what is exact:

- sphere-sphere, sphere-plane, sphere-box (centre inside too), sphere-capsule, sphere-cylinder,
  capsule-capsule, capsule-plane, box-plane, cylinder-plane: closed forms, exact to float32
  round-off. Parallel capsules that lie on each other, a capsule on a plane, a box on a plane and a
  cylinder on a plane (4 rim points upright, 2 along the line on its side) get several points.
- capsule-box: the core distance is the exact minimum of the convex piecewise quadratic
  |P(t) - clamp(P(t))|^2 (bisection on its monotone derivative); a core that pierces the box is
  separated by SAT over the six axes of the box-segment zonotope (3 faces, 3 edge x segment),
  which is exact for penetration up to the face bias below.
- box-box: SAT over the 15 axes, face axes preferred unless an edge axis is better by
  FACE_BIAS_REL * depth + FACE_BIAS_ABS * size (for stability; this bounds the depth error), then
  Sutherland-Hodgman clipping of the incident feature against the reference face; edge-edge gives
  one point. Apart boxes also run GJK, since for vertex-vertex or vertex-edge closest features the
  gap exceeds every SAT axis.
- cylinder-box, cylinder-capsule, cylinder-cylinder (approximate): GJK distance on support
  functions, made to handle penetration by a proximal iteration: b is shifted along the current
  best normal u until the cores are PROXIMAL_GAP * size apart, and the shifted pair's closest
  direction from GJK becomes the next u. Each step raises s(n) = min_b n.x - max_a n.x, and a fixed
  point is a stationary point of s on the unit sphere, i.e. the penetration normal. The start is
  the best of a small SAT over the shapes' axes, their cross products and the centre line; an
  overlap deeper than DEEP_PENETRATION * size is also started from the centre line and the best
  other axis, since its depth can have several local maxima. The separation is s(n) evaluated
  exactly along the final normal, so it never exceeds the true signed distance. Where a cylinder
  touches with its side the normal is polished with the closed form of the capsule on its axis,
  and it is snapped onto a face (box face, cylinder cap) when that loses no separation, which makes
  side and resting face contacts exact; rim contacts keep the iteration's normal. Against a
  float64 reference on 1800 random poses of 0.2-0.8 m shapes: |separation error| <= 1.5e-5 m and
  normal within 0.5 degrees for |separation| < 0.05 m, |separation error| <= 1e-4 m for overlaps
  up to 0.8 m deep. Manifold points come from clipping the supporting features (box
  face/edge, cylinder cap as an inscribed CAP_SIDES-gon, side line, capsule segment) against each
  other, plus the deepest point when clipping missed it; they lie on the true surfaces, and the
  contact area of a cap is the inscribed polygon, up to r (1 - cos(pi / CAP_SIDES)) = 0.076 r
  inside the rim.

Feature ids (contact_feature) stay the same while the same features touch: for clipped points
(reference feature, incident feature, the two clip lines that meet at the point); for plane
contacts the vertex, end or rim-point index; 0 for single-point contacts.

The package follows those methods, one file a section: ``constants`` (tolerances, vector types,
the Convex shape), ``geometry``, ``support`` (support functions and features), ``manifold``
(candidates, reduction, clipping), ``gjk``, ``pairs`` (the pair routines) and ``dispatch`` (the
pair table and the kernels). A new shape is a support function, its pair routines and a row and
column of the table in ``dispatch``.
"""

from .constants import CAP_SIDES, MAX_CANDIDATES, MAX_MANIFOLD_POINTS  # noqa: F401
from .dispatch import PAIR_ROUTINE, narrowphase, reuse_manifolds  # noqa: F401
