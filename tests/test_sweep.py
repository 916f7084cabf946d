"""Sweeps on Ray (warpbody/sweep.py, examples/sweep.py) on a local 2-CPU Ray cluster: the rows
equal the same sweep run in one process, bit for bit, however it is chunked; a worker killed in
the middle of a task is retried and the rows are still complete and the same; a combination
warpbody refuses, or a task that raises, fails in its own rows with warpbody's error."""

import os
import signal
import sys

import pytest

ray = pytest.importorskip("ray")

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "examples"))

import warpbody as wb  # noqa: E402
import sweep  # noqa: E402  (examples/sweep.py)
from warpbody.sweep import ERROR, map_worlds, write_table  # noqa: E402

SECONDS = 1.0
PARAMS = sweep.grid([0.1, 0.5], [0.0, 0.5], [1, 3])  # 8 towers: sliding and standing, bouncing or not


def _task(chunk):
    return sweep.stack_task(chunk, SECONDS)


@pytest.fixture(scope="module")
def cluster():
    # examples/sweep.py is no module the workers can import: it travels by value (map_worlds sends
    # the task's own module so; the tasks here are this module's and call into that one)
    ray.cloudpickle.register_pickle_by_value(sweep)
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False,
             runtime_env={"env_vars": {"PYTHONPATH": os.path.dirname(os.path.dirname(os.path.abspath(wb.__file__)))}})
    yield
    ray.shutdown()


@pytest.fixture(scope="module")
def reference():
    """The sweep in this process, all eight towers in one World."""
    return map_worlds(_task, PARAMS, chunk_size=len(PARAMS), local=True)


def test_the_reference_rows_are_physics(reference):
    assert len(reference) == 8 and not any(ERROR in r for r in reference)
    by = {(r["height"], r["friction"], r["restitution"]): r for r in reference}
    assert by[(1, 0.1, 0.0)]["slid"] > 0.1  # sqrt(0.6 · 0.1) = 0.24 < tan 15° = 0.27: it slides
    assert by[(1, 0.5, 0.0)]["slid"] < 0.02  # 0.55 > 0.27: it stays
    assert all(r["stands"] for r in reference if r["height"] == 1)


def test_ray_gives_the_rows_of_one_process_bit_for_bit(cluster, reference):
    """One world a task (so some tasks have no bouncing body: no restitution pass in their step)
    and three worlds a task: the same rows as one World of eight, every float equal."""
    for chunk in (1, 3):
        rows = map_worlds(_task, PARAMS, chunk_size=chunk)
        assert rows == reference, chunk


def test_a_killed_worker_is_retried_and_the_rows_are_the_same(cluster, reference, tmp_path):
    marker = str(tmp_path / "killed")

    def dies_once(chunk):
        if chunk[0]["height"] == 3 and not os.path.exists(marker):
            open(marker, "w").close()
            os.kill(os.getpid(), signal.SIGKILL)  # the worker process is killed in the middle of its task
        return sweep.stack_task(chunk, SECONDS)

    rows = map_worlds(dies_once, PARAMS, chunk_size=2, max_retries=2)
    assert os.path.exists(marker)  # a worker did die
    assert rows == reference


def test_bad_parameters_fail_in_their_rows_only(cluster, reference, tmp_path):
    bad = {"friction": -1.0, "restitution": 0.0, "height": 2}
    rows = map_worlds(_task, PARAMS[:4] + [bad] + PARAMS[4:], chunk_size=3)
    assert len(rows) == 9
    assert "InvalidArgumentError" in rows[4][ERROR] and "friction" in rows[4][ERROR]
    assert rows[:4] + rows[5:] == reference  # the same chunk's other worlds too

    def refuses(chunk):
        if any(p["height"] == 3 for p in chunk):
            raise wb.InvalidArgumentError("height 3 is refused by this task")
        return sweep.stack_task(chunk, SECONDS)

    rows = map_worlds(refuses, PARAMS, chunk_size=2)
    for r, ref in zip(rows, reference):
        if r["height"] == 3:
            assert r[ERROR] == "InvalidArgumentError: height 3 is refused by this task"
        else:
            assert r == ref
    path = write_table(rows, str(tmp_path / "rows.csv"))
    text = open(path).read().splitlines()
    assert text[0].split(",")[:3] == ["friction", "restitution", "height"] and len(text) == 9


def test_the_example_writes_its_table_and_plot(cluster, tmp_path, capsys):
    csv_path, png = tmp_path / "s.csv", tmp_path / "s.png"
    rows = sweep.run(sweep.parser().parse_args(["--seconds", "0.5", "--chunk", "3", "--frictions", "0.1", "0.6",
                                                "--restitutions", "0", "--heights", "1", "2", "--csv", str(csv_path),
                                                "--plot", str(png)]))
    assert len(rows) == 4 and csv_path.exists() and png.stat().st_size > 1000
    assert "4 towers on a 15° slope" in capsys.readouterr().out


def test_bad_sweep_arguments_raise_our_errors():
    for call, words in [(lambda: map_worlds("x", PARAMS, local=True), "task"),
                        (lambda: map_worlds(_task, [1, 2], local=True), "params"),
                        (lambda: map_worlds(_task, PARAMS, chunk_size=0, local=True), "chunk_size"),
                        (lambda: map_worlds(_task, PARAMS, local="yes"), "local"),
                        (lambda: write_table("x", "out.csv"), "rows")]:
        with pytest.raises(wb.InvalidArgumentError, match=words):
            call()
