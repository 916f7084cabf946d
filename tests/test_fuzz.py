"""The project's seeded fuzz of the public API (tests/fuzz.py; issue 17): a short run in the fast
suite, and bugs planted in the engine that the fuzz must catch, so that it cannot pass silently.

The long run (100 seeds × 1000 calls) is ``python bench/fuzz.py``; its figures are in
bench/RESULTS.md ("Fuzz")."""

import json
import os
import pathlib
import subprocess
import sys

import pytest

import fuzz

ROOT = pathlib.Path(__file__).resolve().parent.parent


def _env(**extra):
    env = {k: v for k, v in os.environ.items() if k != "WARPBODY_FUZZ_PLANT"}
    env.update(extra)
    env["PYTHONPATH"] = str(ROOT) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    return env


def test_a_short_fuzz_run_of_the_public_api_finds_nothing(tmp_path):
    """4 seeds × 150 calls through the driver, each seed in its own process: no failure, valid and
    invalid calls both exercised, and most of the op table reached."""
    out = tmp_path / "fuzz.json"
    p = subprocess.run([sys.executable, "-m", "tests.fuzz", "--seeds", "0:4", "--calls", "150", "--json", str(out)],
                       cwd=ROOT, env=_env(), capture_output=True, text=True, timeout=900)
    assert p.returncode == 0, p.stdout[-4000:] + p.stderr[-2000:]
    report = json.loads(out.read_text())
    tot = report["totals"]
    assert tot["failures"] == 0 and tot["seeds"] == 4 and tot["calls"] == 600, tot
    assert tot["accepted"] > 300 and tot["rejected"] > 60 and tot["steps"] > 40, tot
    ops = set()
    for r in report["results"]:
        ops.update(r["ops"])
    assert len(ops) >= 30, sorted(ops)  # op names as the report gives them (create_body, step, ray_test, ...)
    assert "seed" in p.stdout and "total" in p.stdout  # the table


# (planted bug, the ops that reach it, calls, the failure kind the fuzz must report)
PLANTS = [
    ("wake_on_bad_points", "apply,activation,step", 200, "refused call changed the world"),  # issue 17, item 7
    ("type_error", "ray_test", 100, "undocumented exception"),  # item 6
    ("nan_after_step", "create_body,step", 60, "non-finite"),  # item 3
    ("spin_gain", "spin_probe,step", 100, "energy"),  # item 4
    ("slot_leak", "churn,create_body,destroy_body,step", 200, "slot leak"),  # item 8
    ("segfault", "render,step", 100, "crash"),
    ("hang", "step", 300, "hang"),  # item 2
]


@pytest.mark.parametrize("plant,ops,calls,kind", PLANTS, ids=[p[0] for p in PLANTS])
def test_a_planted_bug_is_caught_and_the_same_run_without_it_passes(plant, ops, calls, kind):
    ops = ops.split(",")
    timeout = 5.0 if plant == "hang" else fuzz.CALL_TIMEOUT
    bugged = fuzz.run_in_subprocess(1, calls, timeout=600, call_timeout=timeout, env=_env(WARPBODY_FUZZ_PLANT=plant),
                                    ops=ops)
    assert bugged["result"] == "FAIL", bugged
    f = bugged["failure"]
    assert f["kind"] == kind, f
    assert f["call"] and 0 <= f["index"] < calls  # names the call it happened in
    if plant == "segfault":
        assert "SIGSEGV" in f["detail"]
    clean = fuzz.run_in_subprocess(1, calls, timeout=600, env=_env(), ops=ops)
    assert clean["result"] == "ok", clean["failure"]


def test_a_short_fuzz_run_of_many_worlds_finds_nothing(tmp_path):
    """The worlds profile (a World of 2-8 worlds): 3 seeds × 150 calls, no failure, and its own
    ops reached: the many-worlds API, reset_worlds and the independence check."""
    out = tmp_path / "fuzz.json"
    p = subprocess.run([sys.executable, "-m", "tests.fuzz", "--seeds", "0:3", "--calls", "150", "--profile", "worlds",
                        "--json", str(out)], cwd=ROOT, env=_env(), capture_output=True, text=True, timeout=900)
    assert p.returncode == 0, p.stdout[-4000:] + p.stderr[-2000:]
    report = json.loads(out.read_text())
    tot = report["totals"]
    assert tot["failures"] == 0 and tot["calls"] == 450 and tot["rejected"] > 60, tot
    ops = set()
    for r in report["results"]:
        assert "worlds of" in r["world"], r["world"]
        ops.update(r["ops"])
    assert {"independence", "reset_worlds", "bodies_in_world", "create_body", "ray_test"} <= ops, sorted(ops)


# planted bugs of the many-worlds API the worlds profile must catch
WORLD_PLANTS = [
    ("reset_touches_others", "worlds,snapshot,step,apply", 200, "worlds"),
    ("cross_talk", "worlds,step", 120, "worlds"),
]


@pytest.mark.parametrize("plant,ops,calls,kind", WORLD_PLANTS, ids=[p[0] for p in WORLD_PLANTS])
def test_a_planted_many_worlds_bug_is_caught(plant, ops, calls, kind):
    ops = ops.split(",")
    bugged = fuzz.run_in_subprocess(1, calls, timeout=600, env=_env(WARPBODY_FUZZ_PLANT=plant), ops=ops,
                                    profile="worlds")
    assert bugged["result"] == "FAIL", bugged
    assert bugged["failure"]["kind"] == kind, bugged["failure"]
    clean = fuzz.run_in_subprocess(1, calls, timeout=600, env=_env(), ops=ops, profile="worlds")
    assert clean["result"] == "ok", clean["failure"]


def test_a_failure_reproduces_from_its_seed():
    """The report's seed and call count give the same failure at the same call again."""
    env = _env(WARPBODY_FUZZ_PLANT="type_error")
    runs = [fuzz.run_in_subprocess(3, 120, timeout=600, env=env, ops=["ray_test", "create_bodies"]) for _ in range(2)]
    a, b = (r["failure"] for r in runs)
    assert a is not None and (a["index"], a["call"], a["kind"]) == (b["index"], b["call"], b["kind"])


def test_the_invariant_checks_see_a_change():
    """fingerprint() is not vacuous: an impulse, a step and a new body each change it."""
    import numpy as np

    import warpbody as wb

    w = wb.World()
    box = w.create_body(wb.Box((0.5, 0.5, 0.5)), position=(0.0, 2.0, 0.0))
    for call in (lambda: w.apply_impulses(box, np.array([[0.0, 1.0, 0.0]])), lambda: w.step(1 / 60),
                 lambda: w.create_body(wb.Sphere(0.2))):
        before = fuzz.fingerprint(w)
        call()
        after = fuzz.fingerprint(w)
        assert [k for k in before if before[k] != after.get(k)], call
