"""The examples are tests too (issue 2/3)."""

import os
import sys

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "examples"))

import chapter4  # noqa: E402
import stack  # noqa: E402


def test_stack_example_reports_standing_stacks():
    r = stack.run(seconds=3.0, tower_height=10, pyramid_base=8, show_progress=False)
    assert r["bodies"] == 1 + 10 + 36
    assert r["tower_drift_m"] < stack.STANDING_DRIFT and r["pyramid_drift_m"] < stack.STANDING_DRIFT
    assert r["contacts"] > 4 * (10 + 36) and r["ms_per_step"] > 0


def test_stack_example_main_exits_zero(capsys):
    assert stack.main(["--seconds", "0.5", "--tower", "4", "--base", "3"]) == 0
    out = capsys.readouterr().out
    assert "standing" in out and "ms per step" in out


def test_chapter4_example():
    world, scene = chapter4.run(seconds=6.0, verbose=False)
    red = scene.extra["red"]
    assert np.linalg.norm(red.position - scene.extra["red_rest"]) < 0.05


def test_dominoes_wave_wakes_and_everything_sleeps_again():
    import dominoes

    r = dominoes.run(count=12, seconds=14.0, verbose=False)
    assert r["fallen"][-1] == 12  # the wave went all the way
    assert max(r["awake"]) >= 3 and r["awake"][-1] == 0  # woke as it passed, then slept
    assert r["dropped_s"] > 0  # the late frames hit the max_substeps guard


def test_readme_snippets_run():
    import re

    readme = open(os.path.join(os.path.dirname(__file__), "..", "README.md")).read()
    blocks = re.findall(r"```python\n(.*?)```", readme, re.S)
    assert len(blocks) >= 2
    namespace = {}  # one session, as a reader would type them
    for code in blocks:
        exec(compile(code, "README.md", "exec"), namespace)
