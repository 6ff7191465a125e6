"""What the emulated device's screen shows. QEMU's screendump writes a binary PPM of the exact
pixels; these helpers read it, keep it as PNG (the artifacts) and tell a picture from a blank
screen or a text console.

A text console (fbcon) draws with the 16 colours of the VGA palette on black; a blank screen
is one colour. So a screen counts as showing a picture when it has more distinct colours than
the console palette and no single colour covers nearly all of it."""

import struct
import time
import zlib
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

from .guest import GuestError
from .image import SCREEN

CONSOLE_COLOURS = 16
# At most this share of the screen in one colour (a picture with a small drawing on a
# uniform background still passes; an empty screen with a cursor does not).
MAX_DOMINANT = 0.98


@dataclass
class Shot:
    """A screenshot: RGB bytes, row by row."""
    width: int
    height: int
    rgb: bytes

    def pixel(self, x, y):
        i = 3 * (y * self.width + x)
        return tuple(self.rgb[i:i + 3])

    def colours(self, box=None):
        """Colour -> pixel count, over the whole screen or box (x, y, w, h)."""
        x0, y0, w, h = box or (0, 0, self.width, self.height)
        c = Counter()
        for y in range(y0, y0 + h):
            row = self.rgb[3 * (y * self.width + x0):3 * (y * self.width + x0 + w)]
            c.update(row[i:i + 3] for i in range(0, len(row), 3))
        return c

    def verdict(self, box=None):
        """None when the screen (or box) shows a picture, else why not."""
        c = self.colours(box)
        total = sum(c.values())
        top = c.most_common(1)[0][1] / total
        if len(c) == 1:
            return "blank (one colour)"
        if len(c) <= CONSOLE_COLOURS:
            return f"{len(c)} colours: a text console or a blank screen with a cursor"
        if top > MAX_DOMINANT:
            return f"{top:.1%} of it is one colour"
        return None

    def save_png(self, path):
        """Writes the screenshot as an 8-bit RGB PNG."""
        def chunk(kind, data):
            return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
        stride = 3 * self.width
        raw = b"".join(b"\0" + self.rgb[y * stride:(y + 1) * stride] for y in range(self.height))
        Path(path).write_bytes(b"\x89PNG\r\n\x1a\n"
                               + chunk(b"IHDR", struct.pack(">IIBBBBB", self.width, self.height, 8, 2, 0, 0, 0))
                               + chunk(b"IDAT", zlib.compress(raw, 6)) + chunk(b"IEND", b""))


def read_ppm(path):
    """Reads a binary (P6, 8-bit) PPM such as QEMU's screendump."""
    data = Path(path).read_bytes()
    fields, pos = [], 0
    while len(fields) < 4:
        while data[pos:pos + 1].isspace():
            pos += 1
        if data[pos:pos + 1] == b"#":
            pos = data.index(b"\n", pos)
            continue
        end = pos
        while not data[end:end + 1].isspace():
            end += 1
        fields.append(data[pos:end])
        pos = end
    magic, w, h, maxval = fields[0], int(fields[1]), int(fields[2]), int(fields[3])
    if magic != b"P6" or maxval != 255:
        raise ValueError(f"{path}: not an 8-bit binary PPM")
    rgb = data[pos + 1:pos + 1 + 3 * w * h]
    if len(rgb) != 3 * w * h:
        raise ValueError(f"{path}: truncated ({len(rgb)} of {3 * w * h} bytes)")
    return Shot(w, h, rgb)


def screenshot(g, png):
    """The guest's screen now (g: a guest.Guest), kept as the PNG `png`."""
    ppm = Path(png).with_suffix(".ppm")
    g.screendump(ppm)
    s = read_ppm(ppm)
    ppm.unlink()
    s.save_png(png)
    return s


def clear(g, png, step, timeout=15):
    """Blacks the guest's screen and waits until it shows so (the framebuffer's updates
    reach the display a little later), so whatever shows next was drawn after this."""
    g.check(f"head -c {SCREEN[0] * SCREEN[1] * 4} /dev/zero > /dev/fb0", 30, step=step)
    deadline = time.monotonic() + timeout
    while screenshot(g, png).verdict() != "blank (one colour)":
        if time.monotonic() > deadline:
            raise GuestError(step, f"the screen did not turn black after clearing /dev/fb0 ({png})")
        time.sleep(0.5)
