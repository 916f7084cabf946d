"""The interactive application's frame budget: step + render + HUD + blit per frame, every scene.

    python bench/app.py [--scenes chapter4,pile,...] [--size 640x480] [--frames 300] [--chunks 5]
                        [--realtime 3] [--out bench/results/app.json]

Each scene of ``wb.app.SCENES`` runs in ``wb.App`` exactly as the window runs it, from the scene's
start (the pile's boxes raining into the pen, the chapter-4 boxes falling: the busiest seconds):
after 30 warm-up frames, ``--frames`` frames of ``app.update(1/60)`` (one fixed step), ``app.frame()``
(``wb.render`` at the interpolated poses, then the HUD) and ``Window.blit`` (Pillow's ImageTk paste
into the Tk PhotoImage plus the redraw, ``update_idletasks``), timed part by part. Each figure is the
median over ``--chunks`` chunks of the mean ms per frame in that chunk; single run. The window runs
on $DISPLAY, else on an Xvfb this script starts (without either the blit column is left empty).
Targets: chapter4 < 10 ms per frame, pile < 33 ms.

``--realtime S`` then runs the real loop (``Window.tick``: the elapsed wall time into
``update``, so a slow frame takes several fixed steps, at most max_substeps) for S seconds from a
fresh copy of each scene and reports its fps and fixed steps per frame.
"""

import argparse
import json
import os
import platform
import shutil
import subprocess
import sys
import time

import numpy as np
import warp as wp

wp.config.log_level = getattr(wp, "LOG_WARNING", 30)  # no kernel-cache chatter (warp >= 1.19)
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))  # the source tree

import warpbody as wb  # noqa: E402

TARGETS_MS = {"chapter4": 10.0, "pile": 33.0}
PARTS = ("step", "render", "hud", "blit")


def start_display():
    """$DISPLAY, or a fresh Xvfb (returns (name, process or None)); (None, None) when neither."""
    if os.environ.get("DISPLAY"):
        return os.environ["DISPLAY"], None
    if not shutil.which("Xvfb"):
        return None, None
    r, w = os.pipe()
    proc = subprocess.Popen(["Xvfb", "-displayfd", str(w), "-screen", "0", "1280x1024x24", "-nolisten", "tcp"],
                            pass_fds=(w,), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    os.close(w)
    with os.fdopen(r) as f:
        number = f.readline().strip()
    os.environ["DISPLAY"] = ":" + number
    return os.environ["DISPLAY"], proc


def time_scene(name, size, frames, chunks, with_window):
    app = wb.App.from_scene(name, *size)
    window = wb.app.Window(app, f"bench: {name}") if with_window else None

    def one():
        t0 = time.perf_counter()
        app.update(app.fixed_dt)
        image = app.frame()
        if window is not None:
            window.blit(image)
            window.pump()
        total = (time.perf_counter() - t0) * 1e3
        return dict(app.last_timings_ms, total=total)

    for _ in range(30):  # kernels loaded, buffers grown
        one()
    per = max(frames // chunks, 1)
    rows = []
    for _ in range(chunks):
        samples = [one() for _ in range(per)]
        rows.append({k: float(np.mean([s[k] for s in samples])) for k in (*PARTS, "total")})
    med = {k: float(np.median([r[k] for r in rows])) for k in (*PARTS, "total")}
    if window is None:
        med["blit"] = None
    out = {"bodies": app.world.body_count, "awake_at_end": app.world.awake_count,
           "contacts_at_end": app.contact_count(), "ms_per_frame": med,
           "fps": 1000.0 / med["total"], "chunks_ms": rows, "frames": per * chunks,
           "simulated_s": app.world.time}
    if window is not None:
        window.close()
    return out


def realtime(name, size, seconds):
    """The window's own loop for ``seconds``: fps and fixed steps per frame."""
    app = wb.App.from_scene(name, *size)
    window = wb.app.Window(app, f"bench: {name} (real time)")
    for _ in range(10):
        window.tick()
        window.pump()
    steps0, frames, t0 = app.world.step_count, 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        window.tick()
        window.pump()
        frames += 1
    wall = time.perf_counter() - t0
    steps = app.world.step_count - steps0
    window.close()
    return {"fps": frames / wall, "steps_per_frame": steps / frames, "simulated_per_wall": steps * app.fixed_dt / wall}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenes", default=",".join(wb.app.SCENES), help="comma-separated scene names")
    ap.add_argument("--size", default="640x480", help="WxH (default 640x480)")
    ap.add_argument("--frames", type=int, default=300, help="timed frames per scene (default 300)")
    ap.add_argument("--chunks", type=int, default=5, help="chunks the frames are split into (default 5)")
    ap.add_argument("--realtime", type=float, default=3.0, help="seconds of the real loop per scene (0: none)")
    ap.add_argument("--out", default=os.path.join(os.path.dirname(os.path.abspath(__file__)), "results", "app.json"))
    a = ap.parse_args(argv)
    size = tuple(int(v) for v in a.size.lower().split("x"))
    display, xvfb = start_display()
    try:
        results = {"machine": {"platform": platform.platform(), "processor": platform.processor(),
                               "cpus": os.cpu_count(), "python": platform.python_version(),
                               "warp": wp.config.version, "display": display and ("Xvfb " if xvfb else "") + display,
                               "load_average_at_start": os.getloadavg()},  # 2 cores: other jobs show here
                   "command": "python bench/app.py " + " ".join(argv if argv is not None else sys.argv[1:]),
                   "single_run": True, "size": list(size), "targets_ms": TARGETS_MS, "scenes": {}}
        print(f"{size[0]}x{size[1]}, one fixed step per frame; ms per frame, median of {a.chunks} chunks"
              f"{'' if display else ' (no display: no blit)'}; load average at start "
              f"{os.getloadavg()[0]:.2f} on {os.cpu_count()} cpus")
        print(f"{'scene':10s} {'bodies':>6s} {'step':>7s} {'render':>7s} {'hud':>6s} {'blit':>6s} {'total':>7s} "
              f"{'fps':>6s} {'target':>7s}  {'real-time loop':s}")
        for name in a.scenes.split(","):
            r = time_scene(name, size, a.frames, a.chunks, display is not None)
            if a.realtime > 0 and display is not None:
                r["realtime"] = realtime(name, size, a.realtime)
            results["scenes"][name] = r
            m = r["ms_per_frame"]
            blit = f"{m['blit']:6.2f}" if m["blit"] is not None else f"{'-':>6s}"
            target = TARGETS_MS.get(name)
            verdict = f"{'<' if m['total'] < target else '>='}{target:4.0f} ms" if target else ""
            rt = r.get("realtime")
            rt_text = f"{rt['fps']:5.1f} fps, {rt['steps_per_frame']:.2f} steps/frame" if rt else ""
            print(f"{name:10s} {r['bodies']:6d} {m['step']:7.2f} {m['render']:7.2f} {m['hud']:6.2f} {blit} "
                  f"{m['total']:7.2f} {r['fps']:6.1f} {verdict:>7s}  {rt_text}")
    finally:
        if xvfb is not None:
            xvfb.terminate()
            xvfb.wait(timeout=10)
    os.makedirs(os.path.dirname(a.out), exist_ok=True)
    with open(a.out, "w") as f:
        json.dump(results, f, indent=1)
    print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
