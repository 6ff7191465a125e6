"""Tests of the emulated-device tooling that need no guest: `python3 -m unittest discover -s
qemu/emulated` (qemu/device-test runs them first)."""

import io
import math
import struct
import tempfile
import unittest
import zlib
from pathlib import Path

from emulated import apt, capture, cpio, screen


def read_newc(data):
    """name -> (mode, bytes) of a newc archive, as the kernel reads it."""
    out, pos = {}, 0
    while True:
        assert data[pos:pos + 6] == b"070701", f"bad magic at {pos}"
        f = [int(data[pos + 6 + 8 * i:pos + 14 + 8 * i], 16) for i in range(13)]
        mode, size, namesize = f[1], f[6], f[11]
        name = data[pos + 110:pos + 110 + namesize - 1].decode()
        pos += 110 + namesize
        pos += -pos % 4
        body = data[pos:pos + size]
        pos += size
        pos += -pos % 4
        if name == "TRAILER!!!":
            return out
        out[name] = (mode, body)


class Cpio(unittest.TestCase):
    def test_entries_round_trip_with_padding(self):
        buf = io.BytesIO()
        a = cpio.Archive(buf)
        a.directory("etc")
        a.file("etc/x", b"abcde", 0o755)
        a.symlink("lib", "usr/lib")
        a.device("console", 5, 1)
        a.close()
        got = read_newc(buf.getvalue())
        self.assertEqual(got["etc/x"], (0o100755, b"abcde"))
        self.assertEqual(got["lib"], (0o120777, b"usr/lib"))
        self.assertEqual(got["etc"][0], 0o40755)
        self.assertEqual(got["console"][0], 0o20600)
        self.assertEqual(len(buf.getvalue()) % 4, 0)

    def test_tree_adds_the_prefix_directory_and_parents_first(self):
        with tempfile.TemporaryDirectory() as d:
            Path(d, "a/b").mkdir(parents=True)
            Path(d, "a/b/f").write_bytes(b"1")
            buf = io.BytesIO()
            a = cpio.Archive(buf)
            a.tree(d, "usr/x")
            a.close()
            self.assertEqual(list(read_newc(buf.getvalue())), ["usr/x", "usr/x/a", "usr/x/a/b", "usr/x/a/b/f"])


class Sources(unittest.TestCase):
    def test_deb_src_for_this_release_only(self):
        with tempfile.TemporaryDirectory() as d:
            etc = Path(d)
            (etc / "sources.list.d").mkdir()
            (etc / "sources.list.d/debian.sources").write_text(
                "Types: deb\n# a comment\nURIs: http://mirror.example/debian\nSuites: bookworm bookworm-updates\n"
                "Components: main\nSigned-By: /usr/share/keyrings/debian-archive-keyring.gpg\n\n"
                "Types: deb\nURIs: http://off.example\nSuites: bookworm\nComponents: main\nEnabled: no\n")
            (etc / "sources.list.d/third.sources").write_text(
                "Types: deb\nURIs: https://vendor.example\nSuites: nodistro\nComponents: main\n")
            (etc / "sources.list").write_text(
                "deb [arch=amd64 signed-by=/k.gpg] http://sec.example/debian-security bookworm-security main contrib\n"
                "deb http://other.example trixie main\n# deb http://commented bookworm main\n")
            got = apt.source_entries(etc, "bookworm")
        self.assertEqual(got, "Types: deb-src\nURIs: http://mirror.example/debian\nSuites: bookworm bookworm-updates\n"
                              "Components: main\nSigned-By: /usr/share/keyrings/debian-archive-keyring.gpg\n\n"
                              "Types: deb-src\nURIs: http://sec.example/debian-security\nSuites: bookworm-security\n"
                              "Components: main contrib\nSigned-By: /k.gpg\n")

    def test_no_entry_is_an_error(self):
        with tempfile.TemporaryDirectory() as d:
            (Path(d) / "sources.list.d").mkdir()
            with self.assertRaises(apt.AptError):
                apt.source_entries(Path(d), "bookworm")


class Screen(unittest.TestCase):
    def shot(self, pixel):
        w, h = 64, 32
        return screen.Shot(w, h, bytes(c for y in range(h) for x in range(w) for c in pixel(x, y)))

    def test_verdicts(self):
        self.assertEqual(self.shot(lambda x, y: (0, 0, 0)).verdict(), "blank (one colour)")
        # A console: a few palette colours of text on black.
        console = self.shot(lambda x, y: (170, 170, 170) if (x * 7 + y * 3) % 11 == 0 else (0, 0, 0))
        self.assertIn("text console", console.verdict())
        self.assertIsNone(self.shot(lambda x, y: (x * 4, y * 8, 128)).verdict())
        # A 32-colour patch on 1.6% of a uniform screen: too little to be a picture.
        dot = self.shot(lambda x, y: (x * 4, y * 8, 1) if x < 8 and y < 4 else (9, 9, 9))
        self.assertIn("one colour", dot.verdict())

    def test_ppm_in_png_out(self):
        s = self.shot(lambda x, y: (x, y, x ^ y))
        with tempfile.TemporaryDirectory() as d:
            ppm = Path(d, "s.ppm")
            ppm.write_bytes(b"P6\n# qemu\n64 32\n255\n" + s.rgb)
            back = screen.read_ppm(ppm)
            self.assertEqual((back.width, back.height, back.rgb), (64, 32, s.rgb))
            back.save_png(Path(d, "s.png"))
            png = Path(d, "s.png").read_bytes()
        self.assertEqual(struct.unpack(">II", png[16:24]), (64, 32))
        idat = png.index(b"IDAT")
        raw = zlib.decompress(png[idat + 4:idat + 4 + struct.unpack(">I", png[idat - 4:idat])[0]])
        rows = [raw[r * 193 + 1:(r + 1) * 193] for r in range(32)]
        self.assertEqual(b"".join(rows), s.rgb)


class Spots(unittest.TestCase):
    def test_layout_of_src_capture_spots(self):
        c = capture.spot_centres((800, 480), 2)
        self.assertEqual(len(c), 1 + 6 + 12)
        self.assertEqual(c[0], (400, 240))
        radii = sorted({round(math.hypot(x - 400, y - 240), 6) for x, y in c})
        self.assertEqual(radii, [0, 72, 144])
        # Ring 2 is turned by half a spot: no spot straight right of the centre.
        self.assertFalse(any(abs(y - 240) < 1e-9 and x > 500 for x, y in c[7:]))


if __name__ == "__main__":
    unittest.main()
