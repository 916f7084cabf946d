"""UsdPhysics collision filtering → warpbody's group/mask filter bits (load_usd).

A ``PhysicsCollisionGroup`` lists colliders; ``physics:filteredGroups`` turns off collisions between
its colliders and those of the listed groups (a group may list itself), ``invertFilteredGroups``
turns them off against every collider but the listed groups' (the ungrouped ones too), and groups
sharing a ``physics:mergeGroup`` name act as one. Filtering is symmetric: a pair is off when either
side's group filters the other's (Bullet's bit test asks both sides, so one side's mask is enough).

warpbody's filter is Bullet's: a pair collides when (group_a & mask_b) and (group_b & mask_a). Each
(merged) group gets one bit above Bullet's six (bit 6 up: 26 groups at most); a collider in groups
G gets group = their bits and mask = everything but the bits its groups filter, an ungrouped one
keeps Bullet's defaults (DEFAULT_FILTER, or STATIC_FILTER for a static one, and their masks), and a
group that filters the ungrouped colliders takes those two bits out of its mask. This is exact for colliders in
at most one group, or in several that filter alike; otherwise warpbody turns the pair off only when
every group of one side filters the other side (UsdPhysics: when any does) and warns by name.

``PhysicsFilteredPairsAPI`` (pairs of bodies or colliders that never collide) has no bit form: its
pairs ignore each other through ``Body.set_ignore_collision_check`` (Bullet's per-pair filter)."""

import warnings

from ..bodies import DEFAULT_FILTER, STATIC_FILTER, default_filters
from ..errors import InvalidArgumentError, WarpbodyWarning

FIRST_GROUP_BIT = 6  # bits 0-5 are Bullet's DEFAULT … CHARACTER filters
MAX_GROUPS = 31 - FIRST_GROUP_BIT  # bit 31 is the sign: int32 masks stay Bullet's (-1 = all)
_UNGROUPED = ""  # the token for "every collider in no group"


def collision_filters(stage, desc, shapes, rows):
    """(group, mask) int32 arrays for ``rows`` (load._body_rows': every collider's path at index 8,
    mass at index 2), or (None, None) when the stage has no collision groups and no collider carries
    warpbody's own bits (create_bodies' defaults). warpbody:collisionGroup / collisionMask on a
    collider (what UsdRecorder writes for bits other than Bullet's defaults, on each of a compound's
    colliders) are taken as they are; a body's colliders that carry different ones are reported, and
    its first collider's taken (warpbody filters whole bodies)."""
    group, mask = _group_bits(stage, desc, shapes, rows)
    own = []
    for i, row in enumerate(rows):
        bits = []
        for c in row[8]:
            p = stage.GetPrimAtPath(c)
            g, m = p.GetAttribute("warpbody:collisionGroup"), p.GetAttribute("warpbody:collisionMask")
            bits.append((g.Get(), m.Get()) if g and g.HasValue() and m and m.HasValue() else None)
        if len(set(bits)) > 1:
            warnings.warn(f"load_usd: {row[0]}: its colliders carry different warpbody:collisionGroup/Mask; a body "
                          f"filters as one, by its first collider's ({row[7]})", WarpbodyWarning, stacklevel=4)
        if bits[0] is not None:
            own.append((i, *bits[0]))
    if own and group is None:
        group, mask = default_filters([row[2] == 0.0 for row in rows])
    for i, g, m in own:
        group[i], mask[i] = g, m
    return group, mask


def _group_bits(stage, desc, shapes, rows):
    """collision_filters' bits from the PhysicsCollisionGroups, or (None, None) without any."""
    from pxr import UsdPhysics

    groups = {str(p): gd for p, gd in desc.get("CollisionGroup", [])}
    if not groups:
        return None, None
    # the group's own attributes: usd-core 26.11's parse leaves invertFilteredGroups unset when it
    # is not authored (read True in one process, False in another)
    schema = {p: UsdPhysics.CollisionGroup(stage.GetPrimAtPath(p)) for p in groups}
    inverted = {p: bool(g.GetInvertFilteredGroupsAttr().Get()) for p, g in schema.items()}
    merged = {p: g.GetMergeGroupNameAttr().Get() or "" for p, g in schema.items()}
    canon = {p: (f"merge:{merged[p]}" if merged[p] else p) for p in groups}
    names = sorted(set(canon.values()))
    if len(names) > MAX_GROUPS:
        raise InvalidArgumentError(f"load_usd: {len(names)} collision groups; warpbody's filter bits hold "
                                   f"{MAX_GROUPS} (bits {FIRST_GROUP_BIT}-30)")
    bit = {n: 1 << (FIRST_GROUP_BIT + k) for k, n in enumerate(names)}
    bit[_UNGROUPED] = DEFAULT_FILTER | STATIC_FILTER
    everyone = set(names) | {_UNGROUPED}
    filters = {n: set() for n in names}
    for p in groups:
        listed = {canon.get(str(t)) for t in schema[p].GetFilteredGroupsRel().GetTargets()} - {None}
        filters[canon[p]] |= (everyone - listed) if inverted[p] else listed
    # (no symmetric closure needed: Bullet's test asks both sides, so one side's mask turns a pair off)

    def bits(members):
        out = 0
        for n in members:
            out |= bit[n]
        return out

    group, mask = default_filters([row[2] == 0.0 for row in rows])  # the ungrouped keep these
    for i, row in enumerate(rows):
        each = [{canon[str(g)] for g in shapes[c][2].collisionGroups if str(g) in canon} for c in row[8]]
        if len({frozenset(m) for m in each}) > 1:
            warnings.warn(f"load_usd: {row[0]}: its colliders are in different collision groups; a body filters "
                          "as one, in all of them", WarpbodyWarning, stacklevel=4)
        mine = set().union(*each)
        if not mine:
            continue
        if len({frozenset(filters[n]) for n in mine}) > 1:
            warnings.warn(f"load_usd: {row[7]}: a collider in collision groups that filter differently "
                          f"({', '.join(sorted(mine))}); its pairs are off only where all of them filter",
                          WarpbodyWarning, stacklevel=4)
        group[i] = bits(mine)
        off = set.intersection(*(filters[n] for n in mine))
        mask[i] = int(mask[i]) & ~bits(off)
    return group, mask


def apply_filtered_pairs(stage, world, handles):
    """PhysicsFilteredPairsAPI: each listed pair of loaded bodies (a target may be a body's prim or
    one of its colliders) ignores each other (``Body.set_ignore_collision_check``); a target that
    was not loaded is reported by name."""
    from pxr import UsdPhysics

    def body_of(path):
        p = stage.GetPrimAtPath(path)
        while p and p.IsValid():
            if str(p.GetPath()) in handles:
                return handles[str(p.GetPath())]
            p = p.GetParent()
        return None

    for prim in stage.Traverse():
        if not prim.HasAPI(UsdPhysics.FilteredPairsAPI):
            continue
        a = body_of(prim.GetPath())
        for target in UsdPhysics.FilteredPairsAPI(prim).GetFilteredPairsRel().GetTargets():
            b = body_of(target)
            if a is None or b is None:
                warnings.warn(f"load_usd: {prim.GetPath()}: physics:filteredPairs names {target}, which is no loaded "
                              "body: that pair is not filtered", WarpbodyWarning, stacklevel=4)
            elif a != b:
                a.set_ignore_collision_check(b)
