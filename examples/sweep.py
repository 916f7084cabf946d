"""A parameter sweep on Ray: towers dropped onto a slope, friction × restitution × height → does
the tower stand, how far did it go. Each Ray task steps one World with a world per combination.

    python examples/sweep.py [--address ADDR | --local] [--chunk 16] [--seconds 3]
                             [--frictions 0.2 0.5 0.8] [--restitutions 0 0.4] [--heights 2 4 6]
                             [--csv sweep.csv] [--plot sweep.png] [--png towers.png]

Every combination is one world of a ``wb.World(worlds=n)``: ``height`` unit boxes (1 kg) stacked with
a 2 cm gap between them, dropped from 1 cm onto a 15° slope (one static ground shared by every
world), with the boxes' friction and restitution set to the combination's. After ``--seconds`` at
60 Hz a row gets ``drift`` (the largest displacement of a box [m]), ``slid`` (the bottom box's
displacement) and ``stands`` (every box within 0.25 m of its start, relative to the bottom box: it
may slide, but it did not topple). Combinations are split into Ray tasks of ``--chunk`` worlds
(``warpbody.sweep.map_worlds``). ``--address`` joins an existing Ray cluster (``ray start --head``
prints the address); without it a local one starts; ``--local`` runs the tasks in this process,
without Ray. The rows are the same in every case, bit for bit: a world steps as it would in any
company. A combination warpbody refuses (a friction of -1) gets its error in its row; the others
run. ``--png`` draws the first 16 combinations' worlds at the end, side by side (those run once
more in this process; ``wb.render_worlds``). Needs ``pip install 'warpbody[distributed]'`` (ray;
matplotlib for ``--plot``).
"""

import itertools
import math
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import warpbody as wb  # noqa: E402
from warpbody.sweep import ERROR, map_worlds, write_table  # noqa: E402

SLOPE_DEG = 15.0
GAP = 0.02  # m between the boxes as they are dropped
LIFT = 0.01  # m above the slope
HZ = 60
TOPPLED = 0.25  # m: a box this far from its start relative to the bottom box means the tower fell


def _slope():
    """(rotation (x, y, z, w) about z, unit normal, unit downhill direction) of the slope."""
    a = math.radians(SLOPE_DEG)
    q = (0.0, 0.0, math.sin(a / 2), math.cos(a / 2))  # the ground box turned about z
    n = np.array([-math.sin(a), math.cos(a), 0.0])
    down = np.array([-math.cos(a), -math.sin(a), 0.0])
    return q, n, down


def tower_positions(height):
    """Centres of a tower of ``height`` unit boxes standing on the slope through the origin."""
    _, n, _ = _slope()
    return np.array([n * (LIFT + 0.5 + k * (1.0 + GAP)) for k in range(height)])


def stack_task(chunk, seconds=3.0, keep_world=False):
    """One World with a world per parameter dict (``height``, ``friction``, ``restitution``); one
    result dict per dict, in order (a dict warpbody refuses: its ``error``); with ``keep_world``,
    (rows, the World)."""
    seconds = wb.validation.positive(seconds, "seconds")
    world = wb.World(worlds=len(chunk), sleeping=False)
    q, _, _ = _slope()
    world.create_body(wb.Box((30.0, 1.0, 30.0)), mass=0.0, position=-np.array(_slope()[1]), rotation=q,
                      friction=0.6, color=wb.scenes.GROUND_COLOR)  # shared by every world: its top face through the origin
    made = []
    for k, p in enumerate(chunk):
        try:
            height = wb.validation.integer(p.get("height"), "height", lo=1, hi=64)
            start = tower_positions(height)
            boxes = world.create_bodies(wb.Box((0.5, 0.5, 0.5)), 1.0, start, rotations=np.tile(q, (height, 1)),
                                        colors=wb.scenes.BOX_COLOR, friction=p.get("friction"),
                                        restitution=p.get("restitution"), worlds=k)
            made.append((boxes, start))
        except wb.WarpbodyError as e:  # nothing was made for this world: it stays empty
            made.append(f"{type(e).__name__}: {e}")
    for _ in range(int(round(seconds * HZ))):
        world.step(1.0 / HZ)
    rows = []
    for m in made:
        if isinstance(m, str):
            rows.append({ERROR: m})
            continue
        boxes, start = m
        moved = world.get_positions(boxes) - start
        relative = moved - moved[0]
        rows.append({"drift": float(np.max(np.linalg.norm(moved, axis=1))),
                     "slid": float(np.linalg.norm(moved[0])),
                     "stands": bool(np.max(np.linalg.norm(relative, axis=1)) < TOPPLED)})
    return (rows, world) if keep_world else rows


def grid(frictions, restitutions, heights):
    return [{"friction": float(f), "restitution": float(r), "height": int(h)}
            for h, f, r in itertools.product(heights, frictions, restitutions)]


def plot(rows, path):
    """drift against friction, a line per (height, restitution), as a PNG (matplotlib)."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as e:
        raise wb.MissingDependencyError(f"--plot draws with matplotlib: pip install 'warpbody[distributed]' ({e})")
    fig, ax = plt.subplots(figsize=(7, 4.5))
    ok = [r for r in rows if ERROR not in r or not r[ERROR]]
    for h in sorted({r["height"] for r in ok}):
        for e in sorted({r["restitution"] for r in ok}):
            line = sorted((r["friction"], r["drift"], r["stands"]) for r in ok if r["height"] == h and r["restitution"] == e)
            if line:
                f, d, s = zip(*line)
                ax.plot(f, d, marker="o", label=f"height {h}, restitution {e:g}")
                ax.scatter([x for x, st in zip(f, s) if not st], [y for y, st in zip(d, s) if not st], marker="x",
                           color="k", zorder=3)
    ax.set_xlabel("friction")
    ax.set_ylabel("largest displacement of a box [m]  (x: toppled)")
    ax.set_yscale("symlog", linthresh=0.01)
    ax.set_title(f"towers dropped on a {SLOPE_DEG:g}° slope")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def parser():
    from _common import add_image_options, parser as _parser  # (here: the tasks travel to Ray's workers by value)

    ap = _parser(__doc__)
    where = ap.add_mutually_exclusive_group()
    where.add_argument("--address", help="join this Ray cluster (default: start a local one)")
    where.add_argument("--local", action="store_true", help="run the tasks in this process, without Ray")
    ap.add_argument("--chunk", type=int, default=16, help="worlds per Ray task (default 16)")
    ap.add_argument("--cpus", type=int, default=None, help="CPUs of the local Ray cluster (default: all)")
    ap.add_argument("--seconds", type=float, default=3.0, help="simulated seconds (default 3)")
    ap.add_argument("--frictions", type=float, nargs="+", default=[0.1, 0.3, 0.5, 0.8],
                    help="the boxes' friction coefficients to sweep")
    ap.add_argument("--restitutions", type=float, nargs="+", default=[0.0, 0.5],
                    help="the boxes' restitutions to sweep")
    ap.add_argument("--heights", type=int, nargs="+", default=[1, 3, 6], help="tower heights [boxes] to sweep")
    ap.add_argument("--csv", metavar="PATH", help="write the table as CSV")
    ap.add_argument("--plot", metavar="PATH", help="plot drift against friction (PNG, matplotlib)")
    add_image_options(ap, "640x480")
    return ap


def run(args):
    """The sweep of parsed ``args``: its rows (printed, written as asked)."""
    params = grid(args.frictions, args.restitutions, args.heights)
    seconds = args.seconds

    def task(chunk):
        return stack_task(chunk, seconds)

    rows = map_worlds(task, params, chunk_size=args.chunk, address=args.address, local=args.local,
                      num_cpus=args.cpus)
    print(f"{len(rows)} towers on a {SLOPE_DEG:g}° slope, {seconds:g} s, {args.chunk} worlds a task "
          f"({'in this process' if args.local else 'on Ray'})")
    print(f"{'height':>6} {'friction':>8} {'restitution':>11} {'stands':>6} {'slid m':>8} {'drift m':>8}")
    for r in rows:
        if r.get(ERROR):
            print(f"{r['height']!s:>6} {r['friction']!s:>8} {r['restitution']!s:>11}  error: {r[ERROR]}")
        else:
            print(f"{r['height']:>6} {r['friction']:>8.2f} {r['restitution']:>11.2f} {str(r['stands']):>6} "
                  f"{r['slid']:>8.3f} {r['drift']:>8.3f}")
    if args.csv:
        print(f"wrote {write_table(rows, args.csv)}")
    if args.plot:
        print(f"wrote {plot(rows, args.plot)}")
    if args.png:
        from PIL import Image

        _, world = stack_task(params[:16], seconds, keep_world=True)
        cam = wb.Camera(position=(2.0, 3.0, 7.5), target=(-0.8, 1.2, 0.0), width=320, height=240)
        tiles = wb.render_worlds(world, cam)
        wb.save_png(np.asarray(Image.fromarray(tiles).resize(args.size, Image.LANCZOS)), args.png)
        print(f"wrote {args.png}")
    return rows


def main(argv=None):
    run(parser().parse_args(argv))
    return 0


if __name__ == "__main__":
    main()
