"""Rasterizer cost: 640×480 images of 1000 boxes, warpbody against pybullet's TinyRenderer.

    python bench/render.py [--boxes 1000] [--width 640] [--height 480] [--frames 20] [--settle 240]
                           [--out bench/results/render.json]

The scene is ``wb.scenes.pile`` (the boxes rained into a walled pen) after ``--settle`` steps,
seen from high above the pen so that the whole pile is in view. warpbody renders it with
``wb.render`` (solid flat-shaded bodies, depth buffer), also with wireframe + AABB debug lines and
with the id image; pybullet renders the same bodies (replicated by bench/peers.py, same camera:
computeViewMatrix + computeProjectionMatrixFOV with our fov, aspect, near, far) with
``getCameraImage(..., renderer=ER_TINY_RENDERER)``. As a cross-check of the projections, the
share of pixels where pybullet's segmentation mask names the same body as our id image is
reported. Every ms figure is the median over ``--frames`` frames after 3 warm-up frames, single run.
"""

import argparse
import json
import os
import platform
import sys
import time

import numpy as np
import warp as wp

wp.config.log_level = getattr(wp, "LOG_WARNING", 30)  # no kernel-cache chatter (warp >= 1.19)
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import warpbody as wb  # noqa: E402
from peers import build_pybullet  # noqa: E402


def median_ms(fn, frames, warmup=3):
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(frames):
        t0 = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t0) * 1e3)
    return float(np.median(times)), [float(t) for t in times]


def pile_scene(boxes, settle, width, height):
    world = wb.World()
    wb.scenes.pile(world, boxes)
    for _ in range(settle):
        world.step(1 / 60)
    cam = wb.Camera(position=(0.0, 30.0, 6.0), target=(0.0, 0.0, 0.0), fov_y=45.0, near=0.1, far=200.0,
                    width=width, height=height)
    return world, cam


def grid_scene(boxes, settle, width, height):
    """Boxes on a grid on the ground, each turned about y: every box is in plain view."""
    world = wb.World()
    wb.scenes.ground(world)
    cols = int(np.ceil(np.sqrt(boxes * 1.6)))
    k = np.arange(boxes)
    pos = np.stack([(k % cols - (cols - 1) / 2) * 1.5, np.full(boxes, 0.5),
                    (k // cols - (boxes // cols - 1) / 2) * 1.5], axis=1)
    yaw = np.random.default_rng(0).uniform(0, np.pi, boxes)
    rot = np.stack([np.zeros(boxes), np.sin(yaw / 2), np.zeros(boxes), np.cos(yaw / 2)], axis=1)
    world.create_bodies(wb.Box((0.5, 0.5, 0.5)), masses=1.0, positions=pos, rotations=rot,
                        colors=wb.scenes.BOX_COLOR)
    cam = wb.Camera(position=(0.0, 42.0, 30.0), target=(0.0, 0.0, 1.0), fov_y=50.0, near=0.1, far=200.0,
                    width=width, height=height)
    return world, cam


def pybullet_frame(peer, cam):
    p = peer.p
    view = p.computeViewMatrix(cam.position.tolist(), cam.target.tolist(), cam.up.tolist(),
                               physicsClientId=peer.cid)
    proj = p.computeProjectionMatrixFOV(cam.fov_y, cam.aspect, cam.near, cam.far, physicsClientId=peer.cid)

    def frame():
        return p.getCameraImage(cam.width, cam.height, view, proj, renderer=p.ER_TINY_RENDERER,
                                physicsClientId=peer.cid)

    return frame


def run_scene(world, cam, frames):
    rows = {}
    rows["warpbody solid"] = median_ms(lambda: wb.render(world, cam), frames)
    rows["warpbody solid + wireframe + AABB lines"] = median_ms(
        lambda: wb.render(world, cam, debug_mode=wb.DBG_DRAW_WIREFRAME | wb.DBG_DRAW_AABB), frames)
    rows["warpbody solid + id image"] = median_ms(lambda: wb.render(world, cam, return_ids=True), frames)
    image, ids = wb.render(world, cam, return_ids=True)
    triangles = int(world.viz.renderer.body_triangle_scan.numpy()[-1])

    peer = build_pybullet(world)
    frame = pybullet_frame(peer, cam)
    rows["pybullet getCameraImage (ER_TINY_RENDERER)"] = median_ms(frame, max(3, frames // 4), warmup=1)
    seg = np.asarray(frame()[4], dtype=np.int64).reshape(cam.height, cam.width)
    # peer body k is warpbody's k-th live body; the mask holds objectUniqueId (+ link bits)
    slots = world.bodies_storage.live_indices()
    lookup = np.full(max(peer.all_ids) + 2, -1, dtype=np.int64)
    lookup[np.asarray(peer.all_ids)] = slots
    pb_ids = np.where(seg >= 0, lookup[np.clip(seg & 0xFFFFFF, 0, len(lookup) - 1)], -1)
    peer.close()
    return {
        "triangles": triangles, "visible_bodies": int(len(np.unique(ids)) - 1),
        "camera": {"position": cam.position.tolist(), "target": cam.target.tolist(), "fov_y": cam.fov_y},
        "ms_per_frame": {k: v[0] for k, v in rows.items()},
        "frames_ms": {k: v[1] for k, v in rows.items()},
        "segmentation_agreement": float(np.mean(pb_ids == ids)), "image": image,
    }


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--boxes", type=int, default=1000)
    ap.add_argument("--width", type=int, default=640)
    ap.add_argument("--height", type=int, default=480)
    ap.add_argument("--frames", type=int, default=20)
    ap.add_argument("--settle", type=int, default=240)
    ap.add_argument("--out", default=os.path.join(os.path.dirname(os.path.abspath(__file__)), "results", "render.json"))
    a = ap.parse_args(argv)

    out = {
        "machine": platform.processor() or platform.machine(), "python": platform.python_version(),
        "warp": wp.config.version, "device": "cpu", "boxes": a.boxes, "width": a.width, "height": a.height,
        "settle_steps": a.settle, "target_ms": 30.0, "scenes": {},
        "note": "single run; each ms figure is the median over its frames after warm-up",
    }
    images = {}
    for name, build in (("pile", pile_scene), ("grid", grid_scene)):
        world, cam = build(a.boxes, a.settle, a.width, a.height)
        out["scenes"][name] = run_scene(world, cam, a.frames)
        images[name] = out["scenes"][name].pop("image")
    print(f"{a.boxes} boxes, {a.width}×{a.height}; pile: rained into a walled pen, {a.settle} steps; "
          "grid: on the ground in plain view")
    print(f"{'renderer':48s} " + " ".join(f"{n + ' ms':>10s} {'ratio':>6s}" for n in out["scenes"]))
    names = list(next(iter(out["scenes"].values()))["ms_per_frame"])
    for row in names:
        cells = []
        for sc in out["scenes"].values():
            ms = sc["ms_per_frame"][row]
            cells.append(f"{ms:10.2f} {ms / sc['ms_per_frame']['warpbody solid']:6.2f}")
        print(f"{row:48s} " + " ".join(cells))
    for name, sc in out["scenes"].items():
        print(f"{name}: {sc['triangles']} triangles, {sc['visible_bodies']} bodies visible, pybullet's "
              f"segmentation names the same body as warpbody's id image at {100 * sc['segmentation_agreement']:.1f} %"
              " of the pixels")
    os.makedirs(os.path.dirname(a.out), exist_ok=True)
    with open(a.out, "w") as f:
        json.dump(out, f, indent=1)
    for name, image in images.items():
        wb.save_png(image, os.path.join(os.path.dirname(a.out), f"render_{name}.png"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
