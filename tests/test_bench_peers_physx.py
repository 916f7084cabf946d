"""The PhysX peer of the benchmarks (bench/peers.py, PhysX 5 through SAPIEN 3): it replicates a warpbody
world faithfully enough to be compared with. Skipped where sapien is not installed."""

import os
import sys

import numpy as np
import pytest

pytest.importorskip("sapien")
sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "bench"))

import peers  # noqa: E402
import warpbody as wb  # noqa: E402

G = 9.81


def test_a_dropped_box_rests_at_its_half_height():
    w = wb.World(gravity=(0.0, -G, 0.0))
    wb.scenes.ground(w)
    w.create_body(wb.Box((0.5, 0.5, 0.5)), mass=1.0, position=(0.0, 1.5, 0.0))  # bottom face 1 m up
    sim = peers.build_physx(w)
    for _ in range(180):
        sim.step()
    p = sim.positions()
    sim.close()
    assert p.shape == (1, 3)
    assert abs(p[0, 1] - 0.5) < 0.01


@pytest.mark.parametrize("hz", [60, 240])
def test_a_free_body_falls_by_half_g_t_squared(hz):
    w = wb.World(gravity=(0.0, -G, 0.0))
    w.create_body(wb.Sphere(0.5), mass=1.0, position=(0.0, 10.0, 0.0))
    sim = peers.build_physx(w, hz=hz)
    n = hz // 2  # 0.5 s
    for _ in range(n):
        sim.step()
    drop = 10.0 - sim.positions()[0, 1]
    sim.close()
    # PhysX integrates semi-implicitly (v first): n steps fall g dt² n (n + 1) / 2, which is
    # g t² / 2 to 1/n (3.3 % at 60 Hz, 0.8 % at 240 Hz)
    dt = 1.0 / hz
    assert drop == pytest.approx(G * dt * dt * n * (n + 1) / 2, rel=1e-3)
    if hz >= 240:
        assert drop == pytest.approx(G * 0.5 ** 2 / 2, rel=0.01)


@pytest.mark.parametrize("solver,iterations", [("pgs", (4, 1)), ("tgs", (10, 1))])
def test_the_peer_reports_and_applies_the_settings_asked(solver, iterations):
    w = wb.World(gravity=(0.0, -G, 0.0))
    wb.scenes.tower(w, 3)
    sim = peers.build_physx(w, hz=60, solver=solver, position_iterations=iterations[0],
                            velocity_iterations=iterations[1])
    s = sim.settings
    assert s["solver"] == solver.upper()
    assert (s["position_iterations"], s["velocity_iterations"]) == iterations
    back = s["readback"]  # what SAPIEN / PhysX report back, not what was asked
    assert back["enable_tgs"] is (solver == "tgs")
    assert (back["position_iterations"], back["velocity_iterations"]) == iterations
    assert back["timestep"] == pytest.approx(1 / 60)
    assert back["linear_damping"] == back["angular_damping"] == 0.0
    assert s["extra_threads"] in (0, None)  # cpu_workers=0: no PhysX worker thread
    assert all((b.solver_position_iterations, b.solver_velocity_iterations) == iterations for b in sim.bodies)
    assert "upper bound" in s["caveat"]
    sim.close()


def test_positions_and_rotations_are_in_slot_order():
    w = wb.World(gravity=(0.0, -G, 0.0))
    scene = wb.scenes.tower(w, 20)
    sim = peers.build_physx(w)
    assert np.allclose(sim.positions(), scene.initial_positions, atol=1e-6)
    for _ in range(30):
        sim.step()
    # the peer reads one packed buffer; each body's own entity pose must agree with its slot
    p, q = sim.positions(), sim.rotations()
    assert np.allclose(p, [b.entity.pose.p for b in sim.bodies], atol=1e-6)
    assert np.allclose(q, [np.roll(b.entity.pose.q, -1) for b in sim.bodies], atol=1e-6)
    assert np.all(p[:, 1] < scene.initial_positions[:, 1] + 1e-3)  # nothing rose
    sim.close()


def test_a_pile_falls():
    w = wb.World(gravity=(0.0, -G, 0.0))
    wb.scenes.pile(w, 1000)
    sim = peers.build_physx(w)
    y0 = sim.positions()[:, 1]
    for _ in range(10):
        sim.step()
    y = sim.positions()[:, 1]
    sim.close()
    assert y.shape == (1000,)
    assert np.mean(y) < np.mean(y0) - 0.1


def test_shapes_are_turned_onto_warpbodys_axes():
    w = wb.World(gravity=(0.0, -G, 0.0))
    w.create_body(wb.Plane((0.0, 1.0, 0.0), 0.25), mass=0.0)  # ground top at y = 0.25
    w.create_body(wb.Capsule(0.2, 0.5), mass=1.0, position=(5.0, 3.0, 0.0))
    w.create_body(wb.Cylinder(0.3, 0.6), mass=1.0, position=(-5.0, 3.0, 0.0))
    w.create_body(wb.Box((0.5, 0.5, 0.5)), mass=1.0, position=(0.0, 3.0, 0.0))
    sim = peers.build_physx(w)
    lo, hi = sim.bodies[0].compute_global_aabb_tight()  # capsule along y: 0.5 + 0.2 each way
    assert np.allclose(hi - lo, [0.4, 1.4, 0.4], atol=1e-4)
    lo, hi = sim.bodies[1].compute_global_aabb_tight()
    assert np.allclose(hi - lo, [0.6, 1.2, 0.6], atol=1e-4)
    for _ in range(90):
        sim.step()
    y = sim.positions()[:, 1]
    sim.close()
    assert np.allclose(y, [0.25 + 0.7, 0.25 + 0.6, 0.25 + 0.5], atol=0.01)


def test_sleeping_can_be_switched():
    w = wb.World(gravity=(0.0, -G, 0.0))
    wb.scenes.ground(w)
    w.create_body(wb.Box((0.5, 0.5, 0.5)), mass=1.0, position=(0.0, 0.5, 0.0))
    sim = peers.build_physx(w)
    for _ in range(90):  # 1.5 s at rest, well past PhysX's 0.4 s wake counter
        sim.step()
    assert sim.sleeping_count() == 0
    assert sim.set_sleeping(True)
    for _ in range(90):
        sim.step()
    assert sim.sleeping_count() == 1
    sim.nudge(0, (0.5, 0.0, 0.0))
    sim.step()
    assert sim.sleeping_count() == 0
    sim.close()


def test_head_to_head_interleaves_and_reports_ratios(tmp_path):
    """Smoke test of bench/head_to_head.py (never pass/fail on speed): every engine got every
    round's chunk, and each warpbody row carries the median of the per-round ratios."""
    import json
    import subprocess

    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    out = tmp_path / "h2h.json"
    cmd = [sys.executable, os.path.join(root, "bench", "head_to_head.py"), "--scenes", "tower20", "--rounds", "3",
           "--frames", "2", "--substeps", "2,auto", "--out", str(out)]
    p = subprocess.run(cmd, cwd=root, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stdout[-2000:] + p.stderr[-4000:]
    engines = json.loads(out.read_text())["scenes"]["tower20"]["engines"]
    assert set(engines) == {"warpbody_2", "warpbody_auto", "physx_pgs_4_1"}
    for label, row in engines.items():
        assert len(row["chunks_ms"]) == 3 and all(t > 0 for t in row["chunks_ms"]), label
    for label in ("warpbody_2", "warpbody_auto"):
        ratios = np.array(engines[label]["chunks_ms"]) / np.array(engines["physx_pgs_4_1"]["chunks_ms"])
        assert engines[label]["ratio_median"] == np.median(ratios)
    assert engines["warpbody_2"]["substeps"] == 2
