"""The initramfs format: cpio "newc" archives, which the kernel unpacks into its root file
system at boot. Several archives may be concatenated into one initrd: later ones add and
replace files, so the large cached part (libraries, modules) stays one file and the small
part that changes (the app, the scripts) is appended per build. Entries are owned by root
with time 0, so equal inputs give equal bytes."""

import os
import stat
from pathlib import Path

_MAGIC = b"070701"


class Archive:
    """A newc archive being written to a binary file object."""

    def __init__(self, out):
        self._out = out
        self._ino = 1

    def _entry(self, name, mode, data=b"", rdev=(0, 0)):
        name = name.strip("/") or "."
        raw = name.encode() + b"\0"
        fields = [self._ino, mode, 0, 0, 2 if stat.S_ISDIR(mode) else 1, 0, len(data),
                  0, 0, rdev[0], rdev[1], len(raw), 0]
        self._ino += 1
        head = _MAGIC + b"".join(b"%08X" % f for f in fields)
        self._out.write(head + raw + b"\0" * (-(len(head) + len(raw)) % 4))
        self._out.write(data + b"\0" * (-len(data) % 4))

    def directory(self, name, mode=0o755):
        """A directory entry (parents are not implied: add them first)."""
        self._entry(name, stat.S_IFDIR | mode)

    def file(self, name, data, mode=0o644):
        """A regular file holding `data`."""
        self._entry(name, stat.S_IFREG | mode, data)

    def symlink(self, name, target):
        """A symbolic link to `target`."""
        self._entry(name, stat.S_IFLNK | 0o777, target.encode())

    def device(self, name, char_major, minor, mode=0o600):
        """A character device node (the kernel needs /dev/console before devtmpfs)."""
        self._entry(name, stat.S_IFCHR | mode, rdev=(char_major, minor))

    def tree(self, root, prefix=""):
        """Directory `root` and everything under it, at `prefix` in the archive, in name order
        (the prefix's parents are not implied)."""
        root = Path(root)
        if prefix:
            self.directory(prefix, stat.S_IMODE(root.stat().st_mode))
        for path in sorted(root.rglob("*")):
            name = f"{prefix}/{path.relative_to(root)}"
            st = path.lstat()
            if stat.S_ISLNK(st.st_mode):
                self.symlink(name, os.readlink(path))
            elif stat.S_ISDIR(st.st_mode):
                self.directory(name, stat.S_IMODE(st.st_mode))
            else:
                self.file(name, path.read_bytes(), stat.S_IMODE(st.st_mode))

    def close(self):
        """Writes the trailer; the archive is complete."""
        self._entry("TRAILER!!!", 0)
