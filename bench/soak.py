"""Soak: a long unattended run of a mixed scene, checked as it goes.

    python bench/soak.py [--steps 100000] [--boxes 300] [--seed 0] [--no-sleeping] [--out bench/results/soak.json]

The scene: a pile of unit boxes in a walled pen, a chain of 8 hinged links hanging from a static
beam, and a ball on a point-to-point rope, at 60 Hz with sleeping on (``--no-sleeping``: every
body awake all along, the solver's path every step). Every 600 steps something
happens, in turn, aimed at the pixel of a random body: a picker grabs the body under it and drags
it for 120 steps; a box is shot at it from the camera (the Bullet book's ShootBox, 40 m/s); the
body under it is destroyed (the book's right click), and the oldest shot box too once more than
20 are alive. Bodies flung out of the pen are destroyed once they fall below y = -20 m.

Checked throughout (the run stops at the first failure):
- finite: the world's own device check raises ``wb.SimulationError`` on any non-finite pose or
  velocity (``on_non_finite="raise"``), and every 10 steps the host checks every live body;
- no energy gain: E = Σ m (½|v|² + g y) + ½ ωᵀIω, sampled every 60 steps; across a sample
  interval in which nothing was applied (no pick, drag, shot or destroy in it or the interval
  before) E may not rise by more than max(0.5 J, 0.1 %) — solver push-out of overlaps can lift a
  body a little, it may not pump;
- flat: body slots (capacity), contact pair capacity and the process's resident memory, at the end
  against the end of the warm-up (the first 10 % of the steps).

Single run. Prints a summary table and writes JSON.
"""

import argparse
import json
import os
import platform
import sys
import time

import numpy as np
import warp as wp

wp.config.log_level = getattr(wp, "LOG_WARNING", 30)
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import warpbody as wb  # noqa: E402

G = 9.81
EVENT_EVERY = 600  # steps between events
DRAG_STEPS = 120
SAMPLE_EVERY = 60
ENERGY_TOL_J, ENERGY_TOL_REL = 0.5, 1e-3
MAX_SHOT = 20


def rss_mb():
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 1e6


class Soak:
    def __init__(self, boxes, seed, sleeping=True):
        self.rng = np.random.default_rng(seed)
        w = self.world = wb.World(on_non_finite="raise", sleeping=sleeping)
        scene = wb.scenes.pile(w, boxes, inner_half=5.0, seed=seed)
        beam = w.create_body(wb.Box((0.2, 0.2, 0.2)), mass=0.0, position=(9.0, 12.0, 0.0))
        links, prev, pivot = [], beam, (0.0, -0.2, 0.0)
        for i in range(8):
            link = w.create_body(wb.Box((0.1, 0.4, 0.1)), mass=1.0, position=(9.0, 11.4 - 0.8 * i, 0.0))
            w.add_constraint(wb.HingeConstraint(link, pivot_a=(0.0, 0.4, 0.0), axis_a=(0.0, 0.0, 1.0), body_b=prev,
                                                pivot_b=pivot, axis_b=(0.0, 0.0, 1.0)),
                             disable_collisions_between_linked_bodies=True)
            links.append(link)
            prev, pivot = link, (0.0, -0.4, 0.0)
        links[-1].linear_velocity = (3.0, 0.0, 0.0)  # the chain swings
        ball = w.create_body(wb.Sphere(0.3), mass=2.0, position=(-9.0, 8.0, 2.0), linear_velocity=(0.0, 0.0, 2.0))
        w.add_constraint(wb.PointToPointConstraint(ball, pivot_a=(0.0, 3.0, 0.0)))  # a 3 m rope to the world
        self.camera = wb.Camera(position=(0.0, 14.0, 26.0), target=(0.0, 3.0, 0.0), fov_y=55, width=320, height=240)
        self.picker = wb.Picker(w, self.camera)
        self.props = {}  # slot → (generation, mass, inertia): read once, when the body is made
        for b in list(scene.dynamic) + links + [ball]:
            self._remember(b)
        self.shot = []
        self.events = {"picks": 0, "drags": 0, "shots": 0, "destroyed": 0}
        self.input_at = -10 ** 9  # last step something was applied

    def _remember(self, b):
        self.props[b.index] = (b.generation, b.mass, np.asarray(b.inertia, dtype=np.float64))

    def energy(self):
        w = self.world
        bodies = w.bodies
        slots = np.asarray([b.index for b in bodies])
        m = np.zeros(len(slots))
        inertia = np.zeros((len(slots), 3))
        for k, s in enumerate(slots):
            entry = self.props.get(int(s))
            if entry is not None:
                m[k], inertia[k] = entry[1], entry[2]
        p, v, om, q = w.positions, w.linear_velocities, w.angular_velocities, w.rotations
        # ω in the body frame: rotate by the conjugate quaternion
        u, s_ = -q[:, :3], q[:, 3:4]
        t = 2.0 * np.cross(u, om)
        om_body = om + s_ * t + np.cross(u, t)
        return float(np.sum(m * (0.5 * np.sum(v * v, axis=1) + G * p[:, 1]))
                     + 0.5 * np.sum(inertia * om_body * om_body))

    def event(self, step):
        kind = (step // EVENT_EVERY) % 3
        w = self.world
        # aim at a random body (what is in front of it is what the ray meets)
        target = w.bodies[int(self.rng.integers(w.body_count))]
        x, y = (int(round(c)) for c in np.asarray(self.camera.project(target.position)).ravel()[:2])
        if kind == 0:
            if self.picker.pick(x, y) is not None:
                self.events["picks"] += 1
                self.drag_until = step + DRAG_STEPS
        elif kind == 1:
            b = w.shoot_box(self.camera, x, y)
            self._remember(b)
            self.shot.append(b)
            self.events["shots"] += 1
        else:
            if w.destroy_at(self.camera, x, y):
                self.events["destroyed"] += 1
            self.shot = [b for b in self.shot if b.is_valid]
            if len(self.shot) > MAX_SHOT:
                w.destroy_body(self.shot.pop(0))
                self.events["destroyed"] += 1
        self.input_at = step

    def run(self, steps):
        w = self.world
        self.drag_until = -1
        warmup = max(steps // 10, 1)
        samples, worst_rise, worst_rise_at = [], 0.0, None
        e_prev, e_prev_step = None, None
        t0 = time.perf_counter()
        for step in range(steps):
            if step % EVENT_EVERY == EVENT_EVERY // 2:
                self.event(step)
            if self.picker.is_holding:
                if step < self.drag_until:
                    t = (step % DRAG_STEPS) / DRAG_STEPS
                    self.picker.drag(int(160 + 100 * np.sin(2 * np.pi * t)), int(100 + 40 * np.cos(2 * np.pi * t)))
                    self.events["drags"] += 1
                else:
                    self.picker.release()
                self.input_at = step
            w.step(1 / 60)
            if step % 10 == 0:
                p, v = w.positions, w.linear_velocities
                if not (np.isfinite(p).all() and np.isfinite(v).all()):
                    raise AssertionError(f"non-finite state at step {step}")
                fallen = np.flatnonzero(p[:, 1] < -20.0)
                if len(fallen):
                    w.destroy_bodies(w.bodies[fallen])
                    self.input_at = step
            if step % SAMPLE_EVERY == 0:
                e = self.energy()
                quiet = e_prev is not None and self.input_at < e_prev_step - SAMPLE_EVERY
                if quiet:
                    rise = e - e_prev
                    if rise > worst_rise:
                        worst_rise, worst_rise_at = rise, step
                    if rise > max(ENERGY_TOL_J, ENERGY_TOL_REL * abs(e_prev)):
                        raise AssertionError(f"energy rose by {rise:.3f} J (from {e_prev:.1f} J) in a quiet "
                                             f"interval ending at step {step}")
                e_prev, e_prev_step = e, step
                samples.append((step, e, w.body_count, w.awake_count))
            if step == warmup:
                at_warmup = {"capacity": w.capacity, "pair_capacity": w.contacts_buffers.capacity,
                             "rss_mb": rss_mb(), "wall_s": time.perf_counter() - t0}
        wall = time.perf_counter() - t0
        end = {"capacity": w.capacity, "pair_capacity": w.contacts_buffers.capacity, "rss_mb": rss_mb()}
        return {"steps": steps, "wall_s": wall, "ms_per_step": wall / steps * 1e3, "events": self.events,
                "worst_quiet_energy_rise_j": worst_rise, "worst_rise_at_step": worst_rise_at,
                "energy_first_j": samples[0][1], "energy_last_j": samples[-1][1],
                "bodies_end": w.body_count, "awake_end": w.awake_count, "warmup": at_warmup, "end": end,
                "rss_growth_mb": end["rss_mb"] - at_warmup["rss_mb"],
                "samples": samples[:: max(len(samples) // 200, 1)]}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=100_000)
    ap.add_argument("--boxes", type=int, default=300)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--no-sleeping", action="store_true", help="every body awake all along")
    ap.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "results", "soak.json"))
    args = ap.parse_args()
    soak = Soak(args.boxes, args.seed, sleeping=not args.no_sleeping)
    result = soak.run(args.steps)
    result.update(boxes=args.boxes, seed=args.seed, sleeping=not args.no_sleeping, machine=platform.processor() or platform.machine(),
                  cpus=os.cpu_count(), warp=wp.config.version, single_run=True)
    rows = [("steps", result["steps"]), ("wall [s]", f"{result['wall_s']:.0f}"),
            ("ms/step", f"{result['ms_per_step']:.2f}"), ("events", result["events"]),
            ("worst energy rise, quiet [J]", f"{result['worst_quiet_energy_rise_j']:.3f}"),
            ("energy first → last [J]", f"{result['energy_first_j']:.0f} → {result['energy_last_j']:.0f}"),
            ("bodies at the end (awake)", f"{result['bodies_end']} ({result['awake_end']})"),
            ("capacity warm-up → end", f"{result['warmup']['capacity']} → {result['end']['capacity']}"),
            ("pair capacity warm-up → end",
             f"{result['warmup']['pair_capacity']} → {result['end']['pair_capacity']}"),
            ("RSS warm-up → end [MB]", f"{result['warmup']['rss_mb']:.0f} → {result['end']['rss_mb']:.0f}")]
    for k, v in rows:
        print(f"{k:32s} {v}")
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    with open(args.out, "w") as f:
        json.dump(result, f, indent=1, default=float)


if __name__ == "__main__":
    main()
