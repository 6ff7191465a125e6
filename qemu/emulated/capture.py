"""qemu/device-test's capture steps: `aperture capture` on the vimc camera, driven from the host
like a user would (the touchscreen through QMP), then the session checked and rendered on the
host. Written against DESIGN.md's command line

    aperture capture --camera libcamera[:N]|replay:SESSION --mode spots|stream --out SESSION
      [--rings N] [--frames N] [--touch auto|DEVICE|none|replay:LOG] [--rotate 0|90|180|270]
      [--screen /dev/fbN|png:DIR[:WxH]]

and the SPOTS layout of src/capture/spots.rs (mirrored in `spot_centres`)."""

import json
import math
import subprocess
import time
from pathlib import Path

from . import image
from .guest import GuestError
from .screen import clear, screenshot

RINGS = 1
STREAM_FRAMES = 6
# libcamera 0.0.3's vimc pipeline offers up to 4096x2160 and cuts widths and heights to
# multiples of 6 (src/libcamera/pipeline/vimc/vimc.cpp, validate): the largest still.
VIMC_LARGEST = (4092, 2160)


# The focus region, detail pixels: the top left corner of the colour squares (scene), about
# one and a half squares each way, so that the pattern's repeat (one square along the
# diagonal) takes it out of the frame and it fits in one place only.
FOCUS = (16, 16, 760, 400)


class CaptureError(GuestError):
    """A capture check failed."""


def spot_centres(screen, rings):
    """The spots' centres with the pattern at the screen centre (src/capture/spots.rs,
    Layout::new): the centre spot, then ring k of radius k R / rings with 6k spots, R = 0.3 of
    the shorter side, even rings turned by half a spot."""
    cx, cy = screen[0] / 2, screen[1] / 2
    step = 0.3 * min(screen) / rings
    centres = [(cx, cy)]
    for k in range(1, rings + 1):
        n = 6 * k
        phase = math.pi / n if k % 2 == 0 else 0.0
        centres += [(cx + step * k * math.cos(phase + 2 * math.pi * i / n),
                     cy + step * k * math.sin(phase + 2 * math.pi * i / n)) for i in range(n)]
    return centres


def scene(g, step):
    """The scene in front of vimc's camera: 100% colour squares without the sensor's text. The
    squares are drawn relative to the frame size, so the still (4092x2160) and the viewfinder
    frames (636x480) show one scene and the frames register on the still; the default colour
    bars have no texture up and down, and the text is drawn at a fixed pixel size, so a still
    and a frame showing it are not one picture at two sizes."""
    g.check('d=$(media-ctl -d /dev/media0 -e "Sensor B") && v4l2-ctl -d "$d" -c test_pattern=4 -c show_information=2',
            30, step=step)


def drag_focus(g):
    """Drags a box around FOCUS on the detail still, as the pick screen shows it (fitted to the
    screen, centred)."""
    scale = min(image.SCREEN[0] / VIMC_LARGEST[0], image.SCREEN[1] / VIMC_LARGEST[1])
    ox, oy = (image.SCREEN[0] - VIMC_LARGEST[0] * scale) / 2, (image.SCREEN[1] - VIMC_LARGEST[1] * scale) / 2
    x, y, w, h = FOCUS
    (x0, y0), (x1, y1) = ((ox + x * scale, oy + y * scale), (ox + (x + w) * scale, oy + (y + h) * scale))
    g.touch(x0, y0, True)
    for k in range(1, 11):
        g.touch(x0 + (x1 - x0) * k / 10, y0 + (y1 - y0) * k / 10, True)
        time.sleep(0.02)
    g.touch(x1, y1, False)


def _shot(g, art, name):
    return screenshot(g, art / f"{name}.png")


def _wait_screen(g, art, name, step, timeout, unlike=None, running=True):
    """Waits until the screen shows a picture (and one other than `unlike`); returns it. With
    `running`, the capture ending first is a failure."""
    deadline = time.monotonic() + timeout
    while True:
        s = _shot(g, art, name)
        why = s.verdict() or (unlike is not None and s.rgb == unlike.rgb and "unchanged")
        if not why:
            return s
        if running and (status := _status(g, step)) is not None:
            log = g.check(f"tail -n 20 /tmp/{step}.log", 30, step=step)
            raise CaptureError(step, f"aperture capture exited {status} before the {name.split('-')[-1]} showed:\n{log}")
        if time.monotonic() > deadline:
            raise CaptureError(step, f"no {name.split('-')[-1]} on the screen within {timeout} s: {why} ({name}.png)")
        time.sleep(1)


def _start(g, art, step, args, session):
    """Starts `aperture capture ARGS` in the background in the guest, its status kept, on a
    black screen (so what shows next is the capture's)."""
    clear(g, art / f"{step}-cleared.png", step)
    cmd = " ".join(["aperture", "capture", *args])
    g.check(f"rm -rf {session} /tmp/{step}.rc; ({cmd}; echo $? > /tmp/{step}.rc) > /tmp/{step}.log 2>&1 &",
            30, step=step)


def _status(g, step):
    """The capture's exit status, or None while it runs."""
    rc, out = g.run(f"cat /tmp/{step}.rc 2>/dev/null", 30, step=step)
    return int(out) if rc == 0 and out.strip() else None


def _wait_exit(g, step, timeout):
    deadline = time.monotonic() + timeout
    while (status := _status(g, step)) is None:
        if time.monotonic() > deadline:
            log = g.check(f"tail -n 20 /tmp/{step}.log", 30, step=step)
            raise CaptureError(step, f"aperture capture still runs after {timeout} s:\n{log}")
        time.sleep(1)
    if status != 0:
        log = g.check(f"tail -n 20 /tmp/{step}.log", 30, step=step)
        raise CaptureError(step, f"aperture capture exited {status}:\n{log}")


def _frames(g, session, step):
    """Frames the guest's session.json lists now (it is rewritten after each frame)."""
    _, out = g.run(f"grep -o '\"file\": *\"frames/' {session}/session.json 2>/dev/null | wc -l", 30, step=step)
    return int(out.strip() or 0)


def _png_size(path):
    head = Path(path).read_bytes()[:24]
    if head[:8] != b"\x89PNG\r\n\x1a\n":
        raise ValueError(f"{path} is not a PNG")
    return int.from_bytes(head[16:20], "big"), int.from_bytes(head[20:24], "big")


def check_session(folder, mode, frames, step):
    """The copied session: complete, `frames` frames (SPOTS: one a spot), the detail at the
    camera's largest size and larger than every frame. Returns session.json."""
    s = json.loads((folder / "session.json").read_text())
    problems = []
    if s.get("mode") != mode or s.get("complete") is not True:
        problems.append(f"mode {s.get('mode')!r}, complete {s.get('complete')!r}")
    fl = s.get("frames", [])
    if len(fl) != frames:
        problems.append(f"{len(fl)} frames, not {frames}")
    if mode == "spots" and sorted(f.get("spot") for f in fl) != list(range(frames)):
        problems.append(f"spots {sorted(f.get('spot') for f in fl)}, not one frame for each of 0..{frames - 1}")
    detail = (s["detail"]["width"], s["detail"]["height"])
    if detail != VIMC_LARGEST or _png_size(folder / s["detail"]["file"]) != detail:
        problems.append(f"detail {detail} (file {_png_size(folder / s['detail']['file'])}), not the largest {VIMC_LARGEST}")
    for f in fl:
        w, h = _png_size(folder / f["file"])
        if w * h >= detail[0] * detail[1]:
            problems.append(f"{f['file']} is {w}x{h}, not smaller than the detail")
    if problems:
        raise CaptureError(step, f"{folder}: " + "; ".join(problems))
    return s


def render(folder, out, step):
    """`aperture render` of the session on the host (the dev build qemu/test made)."""
    host = image.ROOT / "target" / "debug" / "aperture"
    subprocess.run(["cargo", "build", "--locked", "--bin", "aperture"], cwd=image.ROOT, check=True)
    focus = ",".join(map(str, FOCUS))
    r = subprocess.run([str(host), "render", str(folder), "--focus", focus, "--out", str(out), "--preset", "fast",
                        "--quiet"], capture_output=True, text=True, timeout=900)
    if r.returncode != 0 or _png_size(out) != VIMC_LARGEST:
        raise CaptureError(step, f"aperture render {folder} failed (exit {r.returncode}): {r.stderr.strip()[-500:]}")


def spots(g, art, times):
    """SPOTS: the viewfinder with the spots, a touch path entering every spot (each waits for
    its frame), a tap on a focus region, the preview, the session copied out and rendered."""
    step, session = "spots", "/data/spots"
    scene(g, step)
    started = time.monotonic()
    _start(g, art, step, ["--camera", "libcamera", "--mode", "spots", "--out", session, "--rings", str(RINGS),
                     "--screen", "/dev/fb0", "--touch", "auto"], session)
    _wait_screen(g, art, "spots-viewfinder", step, 180)
    times["capture start to live viewfinder"] = round(time.monotonic() - started, 1)
    centres = spot_centres(image.SCREEN, RINGS)
    x, y = centres[0]
    g.touch(x, y, True)  # the finger lands: the pattern centres on it
    for i, (sx, sy) in enumerate(centres):
        n = max(1, int(math.hypot(sx - x, sy - y) / 8))
        for k in range(1, n + 1):
            g.touch(x + (sx - x) * k / n, y + (sy - y) * k / n, True)
            time.sleep(0.02)
        x, y = sx, sy
        deadline = time.monotonic() + 60
        while _frames(g, session, step) < i + 1:
            if time.monotonic() > deadline:
                raise CaptureError(step, f"no frame for spot {i} at ({sx:.0f}, {sy:.0f}) within 60 s")
            time.sleep(0.3)
        if i == len(centres) // 2:
            _shot(g, art, "spots-half")
    g.touch(x, y, False)
    taken = _shot(g, art, "spots-taken")
    drag_focus(g)
    # The preview may be the capture's last picture: its exit does not fail this wait.
    _wait_screen(g, art, "spots-preview", step, 600, unlike=taken, running=False)
    _wait_exit(g, step, 120)
    g.check(f"cp -r {session} {art}/spots-session", 120, step=step)
    check_session(art / "spots-session", "spots", len(centres), step)
    render(art / "spots-session", art / "spots-render.png", step)


def stream(g, art, times):
    """STREAM for a handful of frames; its frame times give the viewfinder's rate."""
    step, session = "stream", "/data/stream"
    scene(g, step)
    _start(g, art, step, ["--camera", "libcamera", "--mode", "stream", "--out", session, "--frames", str(STREAM_FRAMES),
                     "--screen", "/dev/fb0", "--touch", "auto"], session)
    _wait_screen(g, art, "stream-viewfinder", step, 180)
    deadline = time.monotonic() + 120
    while _frames(g, session, step) < STREAM_FRAMES:
        if time.monotonic() > deadline:
            raise CaptureError(step, f"{_frames(g, session, step)} of {STREAM_FRAMES} frames after 120 s")
        time.sleep(0.3)
    # The frames taken, the detail still waits for the focus tap.
    time.sleep(2)
    picking = _shot(g, art, "stream-pick")
    drag_focus(g)
    _wait_screen(g, art, "stream-preview", step, 600, unlike=picking, running=False)
    _wait_exit(g, step, 300)
    g.check(f"cp -r {session} {art}/stream-session", 120, step=step)
    s = check_session(art / "stream-session", "stream", STREAM_FRAMES, step)
    t = [f["t_ms"] for f in s["frames"]]
    if t[-1] > t[0]:
        times["stream frames per second"] = round((len(t) - 1) * 1000 / (t[-1] - t[0]), 2)


def no_camera(g, art, limit):
    """Without a camera `aperture capture` must exit with an error naming it, within `limit`."""
    step = "no-camera"
    start = time.monotonic()
    rc, out = g.run("aperture capture --camera libcamera --mode spots --out /data/nocam --screen /dev/fb0 --touch none",
                    limit, step=step)
    if rc == 0 or "camera" not in out.lower() or time.monotonic() - start > limit:
        raise CaptureError(step, f"aperture capture without a camera: exit {rc}, {out.strip()[-300:]!r}")
