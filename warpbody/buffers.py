"""Declared device buffers: the storage classes (BodyStorage, ContactBuffers, JointStorage) list
each of their Warp arrays once, as a class attribute with dtype, unit and meaning, so that
``storage.position`` goes to its declaration and the tables of the docs come from the code.

The owner keeps the arrays in ``self.arrays`` (name → wp.array) and allocates them from
``fields(type(self))``; ``per`` says which of the owner's lengths an array has (the owner's
``_length`` maps it to a count), ``rows`` how many rows it holds per item.
"""


class Buffer:
    """One declared Warp array of a storage class (see the module docstring)."""

    def __init__(self, dtype, unit, doc, per="slot", rows=1):
        self.dtype, self.unit, self.doc, self.per, self.rows = dtype, unit, doc, per, rows
        self.name = None

    def __set_name__(self, owner, name):
        self.name = name

    def __get__(self, obj, objtype=None):
        if obj is None:
            return self
        return obj.arrays[self.name]

    def __set__(self, obj, value):
        obj.arrays[self.name] = value


def fields(cls):
    """The Buffers declared on ``cls``, in declaration order."""
    return [v for v in vars(cls).values() if isinstance(v, Buffer)]


def describe(cls, lengths):
    """The buffer table of ``cls`` as text: name, length, dtype, unit, meaning. ``lengths`` maps
    each ``per`` to how the docs write it (e.g. {"pair": "P"})."""
    rows = []
    for f in fields(cls):
        n = lengths[f.per]
        n = f"({n},)" if f.rows == 1 else f"({f.rows}·{n},)"
        dt = _dtype_name(f.dtype)
        rows.append(f"{f.name:28s} {n:9s} {dt:8s} {f.unit:12s} {f.doc}")
    return "\n".join(rows)


def _dtype_name(dtype):
    shape = getattr(dtype, "_shape_", None)
    if shape is not None and len(shape) == 1:
        scalar = getattr(getattr(dtype, "_wp_scalar_type_", None), "__name__", "")
        return f"vec{shape[0]}" + ("i" if scalar.startswith("int") else "")
    if shape is not None and len(shape) == 2:
        return f"mat{shape[0]}x{shape[1]}"
    return {float: "f32", int: "int32"}.get(dtype, getattr(dtype, "__name__", str(dtype)))
