"""The storage classes declare every device buffer once, with dtype, unit and meaning: a world's
arrays are exactly the declared ones (nothing allocated behind the declarations), each documented."""

import pytest
import warp as wp

import warpbody as wb
from warpbody.bodies import BodyStorage
from warpbody.buffers import fields
from warpbody.contacts import ContactBuffers
from warpbody.joints import JointStorage


def _world():
    w = wb.World()
    t = wb.scenes.tower(w, 3)
    w.add_constraint(wb.PointToPointConstraint(t.dynamic[2], (0.0, 0.5, 0.0)))
    w.step(1 / 60)
    return w


@pytest.mark.parametrize("cls,get", [(BodyStorage, lambda w: w.bodies_storage),
                                     (ContactBuffers, lambda w: w.contacts_buffers),
                                     (JointStorage, lambda w: w.joint_storage)], ids=lambda x: getattr(x, "__name__", ""))
def test_arrays_are_the_declared_buffers(cls, get):
    store = get(_world())
    declared = {f.name: f for f in fields(cls)}
    assert set(store.arrays) == set(declared)
    for name, f in declared.items():
        assert f.doc and f.unit, name  # every buffer says what it holds and in what unit
        a = getattr(store, name)
        assert isinstance(a, wp.array) and a.dtype == {int: wp.int32, float: wp.float32}.get(f.dtype, f.dtype), name
    assert len(cls.describe().splitlines()) == len(declared)
