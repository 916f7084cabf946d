"""Cost of one contact-solver velocity pass, replayed alone from a captured graph.

    python bench/solver_pass.py [--scene islands|pile] [--sweeps 4] [--relax]

Builds the scene (the islands settle 30 steps, the pile 300), then captures one
``contact_solver.solve`` call (every color of the last step's batches, in order) and times its
replay: the solver's inner loop without the rest of the step. Single run; the figure is the mean of
50 replays. The lane width is kernels/constraint_graph.BATCH_LANES; the same script runs against an
older checkout (PYTHONPATH) whose ``solve`` has the same signature.
"""

import argparse
import time

import warp as wp

wp.config.log_level = getattr(wp, "LOG_WARNING", 30)
import warpbody as wb  # noqa: E402
from warpbody import contact_solver as cs  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scene", choices=("islands", "pile"), default="islands")
    ap.add_argument("--sweeps", type=int, default=cs.MANIFOLD_SWEEPS, help="sweeps over each manifold's points")
    ap.add_argument("--relax", action="store_true", help="time the relax pass (no bias) instead")
    a = ap.parse_args(argv)
    w = wb.World(sleeping=False)
    if a.scene == "islands":
        wb.scenes.islands(w, 32, 4)
        settle = 30
    else:
        wb.scenes.pile(w, 1000)
        settle = 300
    for _ in range(settle):
        w.step(1 / 60)
    cs.MANIFOLD_SWEEPS = cs.RELAX_SWEEPS = a.sweeps
    b, c, g = w.bodies_storage, w.contacts_buffers, w.constraint_graph
    with wp.ScopedCapture(device=w.device) as cap:
        cs.solve(b, c, g, w.pipeline.dt, w.solver_substeps, use_bias=not a.relax)
    for _ in range(3):
        wp.capture_launch(cap.graph)
    wp.synchronize_device(w.device)
    t0 = time.perf_counter()
    for _ in range(50):
        wp.capture_launch(cap.graph)
    wp.synchronize_device(w.device)  # on CUDA the launches only enqueue
    ms = (time.perf_counter() - t0) / 50 * 1e3
    active = int((c.manifold_point_count.numpy()[: int(c.pair_count.numpy()[0])] > 0).sum())
    print(f"{a.scene}: {active} manifolds, {a.sweeps} sweeps, {'relax' if a.relax else 'biased'} pass: {ms:.3f} ms")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
