"""The real window (warpbody/app.py's App.run): ``examples/app.py`` runs in a subprocess on an
X display (our own Xvfb, else $DISPLAY), xdotool sends it real mouse and key events, and
screenshots of the window (PIL.ImageGrab on that display) show what they did: W draws wireframes,
a left-drag lifts the red box, D turns the blue box's pixels into ground, a right click shoots a
purple box, the window resizes, Esc quits.

Skips (saying why) only where no X server or no xdotool can be had; .ci/run installs Debian's xvfb
and xdotool when they are missing.

    python tests/test_app_window.py docs/app.png     # the README's screenshot (640 × 480)
"""

import os
import shutil
import subprocess
import sys
import time

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SIZE = (320, 240)
HUD_ROWS = 80  # the HUD box's rows at 240 px (its text is near-white; kept out of the counts)


# ---- the display, the app, the screenshots ---------------------------------------------------
def _grabber():
    """A function (display, bbox) → RGB numpy screenshot, or a reason why there is none."""
    try:
        from PIL import ImageGrab, features

        if features.check("xcb"):
            return lambda display, bbox: np.asarray(ImageGrab.grab(bbox=bbox, xdisplay=display).convert("RGB"))
    except ImportError:
        pass
    if shutil.which("import"):  # ImageMagick
        from io import BytesIO

        from PIL import Image

        def grab(display, bbox):
            x, y, w, h = bbox[0], bbox[1], bbox[2] - bbox[0], bbox[3] - bbox[1]
            png = subprocess.run(["import", "-display", display, "-window", "root", "-crop", f"{w}x{h}+{x}+{y}",
                                  "png:-"], capture_output=True, check=True, timeout=30).stdout
            return np.asarray(Image.open(BytesIO(png)).convert("RGB"))

        return grab
    return "no screenshot tool: Pillow without XCB support and no ImageMagick `import`"


class Display:
    """Our own Xvfb (-displayfd picks a free display number), or the $DISPLAY we run under."""

    def __init__(self):
        self.proc = None
        if shutil.which("Xvfb"):
            r, w = os.pipe()
            self.proc = subprocess.Popen(["Xvfb", "-displayfd", str(w), "-screen", "0", "1024x768x24",
                                          "-nolisten", "tcp"], pass_fds=(w,), stdout=subprocess.DEVNULL,
                                         stderr=subprocess.DEVNULL)
            os.close(w)
            with os.fdopen(r) as f:
                number = f.readline().strip()
            if not number:
                self.proc.kill()
                raise RuntimeError("Xvfb did not start")
            self.name = ":" + number
        elif os.environ.get("DISPLAY"):
            self.name = os.environ["DISPLAY"]
        else:
            raise LookupError("no X server: neither Xvfb (apt-get install xvfb) nor $DISPLAY")
        self.env = dict(os.environ, DISPLAY=self.name, PYTHONPATH=ROOT)

    def xdotool(self, *args, timeout=30):
        return subprocess.run(["xdotool", *map(str, args)], env=self.env, capture_output=True, text=True,
                              check=True, timeout=timeout).stdout

    def close(self):
        if self.proc is not None:
            self.proc.terminate()
            self.proc.wait(timeout=10)


class AppWindow:
    """examples/app.py in a subprocess on ``display``; ``shot()`` grabs its window."""

    def __init__(self, display, grab, scene="picking", size=SIZE, extra=()):
        self.display, self.grab = display, grab
        self.title = f"warpbody: {scene}"
        self.proc = subprocess.Popen([sys.executable, os.path.join(ROOT, "examples", "app.py"), "--scene", scene,
                                      "--size", f"{size[0]}x{size[1]}", *extra], cwd=ROOT, env=display.env,
                                     stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        try:
            ids = display.xdotool("search", "--sync", "--onlyvisible", "--name", self.title, timeout=90).split()
        except subprocess.TimeoutExpired:
            self.kill()
            raise AssertionError(f"no window named {self.title!r} within 90 s:\n{self.output()}") from None
        self.id = ids[-1]
        self.wait_until(lambda im: im.std() > 10, "the first frame")  # the label's black until then

    def geometry(self):
        g = dict(line.split("=") for line in self.display.xdotool("getwindowgeometry", "--shell", self.id).split())
        x, y, w, h = (int(g[k]) for k in ("X", "Y", "WIDTH", "HEIGHT"))
        return x, y, x + w, y + h

    def shot(self):
        return self.grab(self.display.name, self.geometry()).astype(np.int32)

    def wait_until(self, ok, what, timeout=30.0):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            assert self.proc.poll() is None, f"the app exited while waiting for {what}:\n{self.output()}"
            im = self.shot()
            if ok(im):
                return im
            time.sleep(0.1)
        path = os.path.join(os.environ.get("TMPDIR", "/tmp"), "test_app_window_timeout.png")
        from PIL import Image

        Image.fromarray(im.astype(np.uint8)).save(path)
        raise AssertionError(f"timed out waiting for {what} (the last screenshot: {path})")

    def move(self, x, y):
        self.display.xdotool("mousemove", "--window", self.id, int(round(x)), int(round(y)))

    def key(self, name):
        self.display.xdotool("key", name)  # the pointer is over the window: it has the keyboard

    def output(self):
        if self.proc.poll() is None:
            return ""
        return self.proc.stdout.read()

    def kill(self):
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(timeout=10)


@pytest.fixture(scope="module")
def display():
    if not shutil.which("xdotool"):
        pytest.skip("no xdotool (apt-get install xdotool): cannot send real events to the window")
    grab = _grabber()
    if isinstance(grab, str):
        pytest.skip(grab)
    try:
        d = Display()
    except LookupError as e:
        pytest.skip(str(e))
    d.grab = grab
    yield d
    d.close()


# ---- pixel classes ----------------------------------------------------------------------------
def reds(im):
    r, g, b = im[..., 0], im[..., 1], im[..., 2]
    return (r > 100) & (g < 0.45 * r) & (b < 0.45 * r)


def blues(im):
    r, g, b = im[..., 0], im[..., 1], im[..., 2]
    return (b > 100) & (r < 0.45 * b) & (g < 0.45 * b)


def purples(im):  # the shot box, (0.5, 0, 1) shaded
    r, g, b = im[..., 0], im[..., 1], im[..., 2]
    return (b > 60) & (r > 0.3 * b) & (r < 0.75 * b) & (g < 0.2 * b)


def lines(im):  # Bullet's wireframe colors: white (active), green (asleep or static)
    below = im[HUD_ROWS:]
    return int(np.sum(np.all(below == (255, 255, 255), axis=2) | np.all(below == (0, 255, 0), axis=2)))


def centroid(mask):
    ys, xs = np.nonzero(mask)
    return np.array([xs.mean(), ys.mean()])


# ---- the test ---------------------------------------------------------------------------------
def test_the_window_answers_real_mouse_and_keys(display):
    import warpbody as wb

    cam = wb.App.from_scene("picking", *SIZE).camera  # the window's camera: where its boxes are drawn
    red_at, blue_at = np.array((-2.0, 0.5, 0.0)), np.array((2.0, 0.5, 0.0))
    ground = np.array(wb.scenes.GROUND_COLOR) * 255
    t0 = time.monotonic()
    app = AppWindow(display, display.grab)
    try:
        started = time.monotonic() - t0
        before = app.shot()
        assert before.shape == (SIZE[1], SIZE[0], 3)
        assert reds(before).sum() > 300 and blues(before).sum() > 300 and purples(before).sum() == 0
        assert np.abs(centroid(reds(before)) - cam.project(red_at)).max() < 12  # drawn where the camera says

        # W: Bullet's wireframes appear (white while awake, green asleep and on the static ground)
        app.move(*cam.project((0.0, 0.0, 3.0)))
        app.key("w")
        wired = app.wait_until(lambda im: lines(im) > lines(before) + 100, "wireframe lines after W")

        # left drag: the red box is picked at its top face and lifted with the cursor
        press = cam.project(red_at + (0.0, 0.45, 0.0))
        lift = cam.project(red_at + (0.0, 2.5, 0.0))
        app.move(*press)
        display.xdotool("mousedown", "1")
        for k in range(1, 11):
            app.move(*(press + (lift - press) * k / 10))
            time.sleep(0.03)
        app.wait_until(lambda im: centroid(reds(im))[1] < centroid(reds(wired))[1] - 25, "the dragged box")
        time.sleep(1.0)  # it comes to rest under the cursor: let go of it there, not in mid-swing
        held = app.shot()
        assert centroid(reds(held))[1] < centroid(reds(wired))[1] - 40
        assert np.abs(centroid(blues(held)) - centroid(blues(wired))).max() < 2  # the other box stayed
        display.xdotool("mouseup", "1")
        app.wait_until(lambda im: abs(centroid(reds(im))[1] - centroid(reds(wired))[1]) < 10, "the box to fall back")

        # D over the blue box: its pixels become ground and sky
        blue_px = cam.project(blue_at)
        region = (slice(int(blue_px[1]) - 25, int(blue_px[1]) + 25), slice(int(blue_px[0]) - 25, int(blue_px[0]) + 25))
        assert blues(app.shot()[region]).sum() > 300
        app.move(*blue_px)
        app.key("d")
        gone = app.wait_until(lambda im: blues(im[region]).sum() == 0, "the destroyed box's pixels to clear")
        near_ground = np.abs(gone[region] - ground[None, None]).max(axis=2) < 60  # lit ground, any shade
        assert near_ground.mean() > 0.5

        # right click: a purple box flies from the eye toward the cursor and lands around the aim
        aim = cam.project((0.0, 0.0, 1.0))
        app.move(*aim)
        display.xdotool("click", "3")
        shot = app.wait_until(lambda im: purples(im[HUD_ROWS:]).sum() > 30, "the shot box")
        assert np.linalg.norm(centroid(purples(shot[HUD_ROWS:])) + (0, HUD_ROWS) - aim) < 80

        # the window resized: the camera's image follows (no black label showing around it)
        display.xdotool("windowsize", app.id, 400, 300)
        big = app.wait_until(lambda im: im.shape[:2] == (300, 400)  # the corner is ground, not the bare window
                             and np.abs(im[-10:, -10:] - ground).max() < 40, "the frame at the new size")
        assert reds(big).sum() > reds(shot).sum()  # seen bigger

        # Esc quits
        app.key("Escape")
        app.proc.wait(timeout=30)
        assert app.proc.returncode == 0, app.output()
        print(f"window up in {started:.1f} s, whole test {time.monotonic() - t0:.1f} s")
    finally:
        app.kill()


def test_run_in_process_quits_on_request_and_raises_what_a_frame_raised(display, monkeypatch):
    import warpbody as wb

    monkeypatch.setenv("DISPLAY", display.name)
    app = wb.App.from_scene("picking", 64, 48)
    app.key_press("q", 0, 0)  # Q (or Esc) before the first frame: run() draws it and returns
    app.run(title="warpbody: quit")
    assert app.quit_requested

    app = wb.App.from_scene("picking", 64, 48)
    frames, real = [], app.frame

    def failing_frame():
        frames.append(1)
        if len(frames) == 5:
            raise RuntimeError("a frame failed")
        return real()

    monkeypatch.setattr(app, "frame", failing_frame)
    with pytest.raises(RuntimeError, match="a frame failed"):  # the window closed, the error reached run()
        app.run(title="warpbody: error")
    assert len(frames) == 5


# ---- the README's screenshot -------------------------------------------------------------------
def save_screenshot(path, scene="chapter4", size=(640, 480)):
    """The window with a few boxes, wireframes on and the HUD: the boxes land, a shot box lands
    beside them, the red box hangs from the cursor (its wireframe red: DISABLE_DEACTIVATION);
    ``path`` (PNG)."""
    from PIL import Image

    import warpbody as wb

    d, app = Display(), None
    try:
        d.grab = _grabber()
        app = AppWindow(d, d.grab, scene=scene, size=size, extra=("--debug", "wireframe"))
        cam = wb.App.from_scene(scene, *size).camera
        time.sleep(3.0)  # the boxes land
        app.move(*cam.project((-3.0, 0.0, 4.0)))
        d.xdotool("click", "3")
        time.sleep(1.5)
        red = centroid(reds(app.shot()))
        app.move(*red)
        d.xdotool("mousedown", "1")
        for k in range(1, 11):
            app.move(red[0] - 2 * k, red[1] - 5 * k)
            time.sleep(0.03)
        time.sleep(1.2)
        Image.fromarray(app.shot().astype(np.uint8)).save(path)
        d.xdotool("mouseup", "1")
        app.key("Escape")
        app.proc.wait(timeout=30)
    finally:
        if app is not None:
            app.kill()
        d.close()
    return path


if __name__ == "__main__":
    sys.path.insert(0, ROOT)  # the source tree's warpbody, as the app subprocess gets
    print(save_screenshot(sys.argv[1] if len(sys.argv) > 1 else os.path.join(ROOT, "docs", "app.png")))
