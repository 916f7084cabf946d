"""Sweeps over many scenes, each task one ``World(worlds=n)``, on Ray (an existing distributed
engine; ``pip install warpbody[distributed]``), not on a scheduler of our own.

``map_worlds(task, params, chunk_size)`` splits ``params`` (one dict per scene) into chunks of
``chunk_size``, runs ``task(chunk)`` for each chunk as a Ray task (``task`` builds one World with a
world per dict and returns one result dict per dict, in order) and gathers the rows in the order of
``params``. Because a world steps bit for bit as it would in any company (warpbody/worlds.py), the
rows do not depend on how the params were chunked, on which machine a chunk ran, or on a retry:
``map_worlds(..., local=True)`` runs the same chunks in this process and gives the same rows.

Failures stay in their rows: a task that raises (a bad parameter: warpbody's own error) marks each
row of its chunk with ``error`` (the exception's type and message); a worker that dies is retried
by Ray (``max_retries``) and, if it never succeeds, its rows say so too. ``write_table`` writes the
rows as CSV.
"""

import csv
import inspect
import os

from . import validation as _v
from .errors import InvalidArgumentError, MissingDependencyError

ERROR = "error"  # the column a failed row's message goes to


def _ray():
    try:
        import ray
    except ImportError as e:
        raise MissingDependencyError("map_worlds runs its tasks on Ray: pip install 'warpbody[distributed]' "
                                     f"(ray), or pass local=True ({e})") from e
    return ray


def _check(task, params, chunk_size):
    if not callable(task):
        raise InvalidArgumentError(f"task must be a function of a list of parameter dicts, got {task!r:.60}")
    try:
        params = list(params)
    except TypeError as e:
        raise InvalidArgumentError(f"params must be a list of dicts, got {params!r:.60}") from e
    for k, p in enumerate(params):
        if not isinstance(p, dict):
            raise InvalidArgumentError(f"params[{k}] must be a dict, got {p!r:.60}")
    chunk_size = _v.integer(chunk_size, "chunk_size", lo=1)
    return params, chunk_size


def _rows(chunk, out):
    """A task's result as rows: one dict per parameter dict, the parameters first."""
    if not isinstance(out, (list, tuple)) or len(out) != len(chunk) or not all(isinstance(r, dict) for r in out):
        return [{**p, ERROR: f"the task returned {type(out).__name__} of {len(out) if hasattr(out, '__len__') else '?'}"
                               f" items, not {len(chunk)} dicts"} for p in chunk]
    return [{**p, **r} for p, r in zip(chunk, out)]


def _failed(chunk, e):
    cause = getattr(e, "cause", None) or e  # (a RayTaskError wraps the task's own exception)
    return [{**p, ERROR: f"{type(cause).__name__}: {cause}".splitlines()[0]} for p in chunk]


def map_worlds(task, params, chunk_size=256, address=None, local=False, max_retries=3, num_cpus=None):
    """Run ``task`` over ``params`` in chunks of ``chunk_size`` (see the module docstring); returns
    the rows, one per dict of ``params``, in its order. ``address``: a Ray cluster to join
    (``ray start --head`` prints it; "auto" finds a local one); None starts a local cluster
    (``ray.init()``, ``num_cpus`` CPUs) whose workers import the warpbody this process imports.
    ``local=True`` runs the chunks here, one after another, without Ray."""
    params, chunk_size = _check(task, params, chunk_size)
    max_retries = _v.integer(max_retries, "max_retries", lo=0)
    chunks = [params[i:i + chunk_size] for i in range(0, len(params), chunk_size)]
    if _v.flag(local, "local"):
        rows = []
        for chunk in chunks:
            try:
                rows.extend(_rows(chunk, task(chunk)))
            except Exception as e:  # noqa: BLE001 - a task's failure is its rows' (as on Ray)
                rows.extend(_failed(chunk, e))
        return rows
    ray = _ray()
    if not ray.is_initialized():
        if address is None:
            here = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
            path = os.pathsep.join(p for p in (here, os.environ.get("PYTHONPATH")) if p)
            ray.init(num_cpus=num_cpus, include_dashboard=False, log_to_driver=False,
                     runtime_env={"env_vars": {"PYTHONPATH": path}})
        else:
            ray.init(address=address, log_to_driver=False)
    module = inspect.getmodule(task)
    if module is not None and not module.__name__.startswith("warpbody"):
        ray.cloudpickle.register_pickle_by_value(module)  # a script's task travels with its code
    remote = ray.remote(max_retries=max_retries)(_run_chunk)
    refs = [remote.remote(task, chunk) for chunk in chunks]
    rows = []
    for chunk, ref in zip(chunks, refs):
        try:
            rows.extend(_rows(chunk, ray.get(ref)))
        except Exception as e:  # noqa: BLE001 - our error inside a RayTaskError, or a worker lost for good
            rows.extend(_failed(chunk, e))
    return rows


def _run_chunk(task, chunk):
    return task(chunk)


def write_table(rows, path):
    """Write ``rows`` (dicts) as a CSV file with the union of their keys as columns, in first-seen
    order; floats as Python writes them (repr: they read back bit for bit)."""
    path = _v.path(path, "path", folder_must_exist=True)
    if not isinstance(rows, (list, tuple)) or not all(isinstance(r, dict) for r in rows):
        raise InvalidArgumentError("rows must be a list of dicts")
    columns = []
    for r in rows:
        columns.extend(k for k in r if k not in columns)
    with open(os.fspath(path), "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=columns)
        w.writeheader()
        for r in rows:
            w.writerow({k: repr(v) if isinstance(v, float) else v for k, v in r.items()})
    return os.fspath(path)
