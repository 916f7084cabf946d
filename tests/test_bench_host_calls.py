"""Smoke test of bench/host_calls.py: a tiny --quick run writes every row with finite timings.

Benchmarks are never pass/fail: the targets are not asserted, only that each row was measured.
"""

import json
import math
import os
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCRIPT = os.path.join(ROOT, "bench", "host_calls.py")
ROWS = ("create_body", "destroy_body", "ray_test", "ray_test_first_after_step", "add_constraint",
        "step_after_add_constraint", "tower_step")


def _positive_finite(x):
    return isinstance(x, (int, float)) and math.isfinite(x) and x > 0


def test_host_calls_quick_writes_every_row(tmp_path):
    out = tmp_path / "host_calls.json"
    cmd = [sys.executable, SCRIPT, "--quick", "--k", "4", "--h", "2", "--n", "6", "--tower", "5",
           "--out", str(out)]
    p = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=240)
    assert p.returncode == 0, p.stdout[-2000:] + p.stderr[-4000:]
    res = json.loads(out.read_text())
    assert res["single_run"] is True
    assert res["machine"]["cpus"] >= 1 and res["machine"]["warp"]
    assert set(ROWS) <= set(res["rows"])
    for key in ROWS:
        row = res["rows"][key]
        assert isinstance(row["meets"], bool), key
        if key == "step_after_add_constraint":
            assert _positive_finite(row["ratio"]), row
            samples = [row["step_after_add"], row["normal_step"]]
        else:
            assert _positive_finite(row["target_us"]), row
            samples = [row["warpbody"]]
            if "median_us" in row.get("pybullet", {}):
                samples.append(row["pybullet"])
        for s in samples:
            assert _positive_finite(s["median_us"]) and _positive_finite(s["min_us"]), (key, s)
            assert s["min_us"] <= s["median_us"] and s["count"] >= 1, (key, s)
    # pybullet is in the venv: its comparison rows were measured too
    for key in ("create_body", "destroy_body", "ray_test", "tower_step"):
        assert "median_us" in res["rows"][key].get("pybullet", {}) or "error" in res["rows"][key]["pybullet"], key
    assert "call | warpbody (median µs) | pybullet | target | meets".replace(" ", "") in \
        p.stdout.replace(" ", "")
