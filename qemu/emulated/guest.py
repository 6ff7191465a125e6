"""Booting the emulated device and driving it: `qemu-system-arm -M virt` with the screen
(virtio-gpu, 800x480), a touchscreen (virtio tablet), the host folder over 9p and a QMP socket,
the serial console on a pipe.

The console carries a small protocol with the guest's /init (aperture.console=loop): after
boot the guest prints a ready marker; the host sends one shell command a line; the guest runs
it with the host folder as working directory and answers with its output, then a marker line
holding the exit status. Every wait here has a deadline; past it the guest is killed and the
error names the step. Everything the console shows is also written to a log file.

The facts behind the command line (PLATFORM.md, "the emulated device"): virt refuses
cortex-a8 (cortex-a15 runs the same Thumb-2 and NEON code); `highmem=off` avoids an ECAM
conflict; `-nic none` avoids a missing ROM; without `virtio-mmio.force-legacy=false` no driver
binds to the virtio-gpu device; `-smp 2` is slower than one CPU under TCG."""

import codecs
import json
import os
import re
import shlex
import signal
import socket
import subprocess
import tempfile
import threading
import time
from pathlib import Path

from .image import SCREEN

READY = "\x1e@@ready\n"
RC = re.compile(r"\x1e@@rc=(\d+)\n")
# The virtio tablet's absolute axes run 0..32767 across the screen.
TABLET_MAX = 32767


class GuestError(Exception):
    """A step on the emulated device failed or ran out of time; `step` names it."""

    def __init__(self, step, message):
        super().__init__(f"{step}: {message}")
        self.step = step


def qemu_args(image, share=None, qmp=None, display="none", vimc=True, app=False, loop=True, memory=512):
    """The qemu-system-arm command line booting `image` (an image.Image)."""
    # The kernel's messages stay on the console (the log) until /init quiets it for the app.
    # cryptomgr.notests: the crypto self-tests take 3-5 s of an emulated boot.
    params = ["console=ttyAMA0", "panic=-1", "cryptomgr.notests",
              f"aperture.console={'loop' if loop else 'shell'}", f"aperture.app={int(app)}",
              f"aperture.vimc={int(vimc)}"]
    args = ["qemu-system-arm", "-M", "virt,highmem=off", "-cpu", "cortex-a15", "-m", str(memory),
            "-nic", "none", "-no-reboot", "-kernel", str(image.vmlinuz), "-initrd", str(image.initrd),
            "-display", display, "-monitor", "none",
            # A person's terminal (loop=False) gets QEMU's Ctrl-A keys; Ctrl-C goes to the guest.
            "-chardev", f"stdio,id=console,signal=off{'' if loop else ',mux=on'}", "-serial", "chardev:console",
            "-global", "virtio-mmio.force-legacy=false",
            "-device", f"virtio-gpu-device,xres={SCREEN[0]},yres={SCREEN[1]}",
            "-device", "virtio-tablet-device"]
    if share is not None:
        share = Path(share).resolve()
        if re.search(r"\s", str(share)):
            raise GuestError("boot", f"the shared folder's path has white space: {share}")
        params.append(f"aperture.share={share}")
        args += ["-fsdev", f"local,id=fs0,path={share},security_model=none",
                 "-device", "virtio-9p-device,fsdev=fs0,mount_tag=host"]
    if qmp is not None:
        args += ["-qmp", f"unix:{qmp},server=on,wait=off"]
    return args + ["-append", " ".join(params)]


def boot_script(image, default_display="gtk"):
    """A shell script that boots `image` (files beside the script) for a person: the app on
    the screen, the serial console (a root shell) on the terminal."""
    args = qemu_args(image, display="@DISPLAY@", app=True, loop=False)
    line = " ".join(shlex.quote(a) for a in args)
    line = line.replace(shlex.quote(str(image.vmlinuz)), '"$here/vmlinuz"')
    line = line.replace(shlex.quote(str(image.initrd)), '"$here/initrd.img"')
    line = line.replace("@DISPLAY@", '"${1:-%s}"' % default_display)
    return f"""#!/bin/sh
# Boots the painted-aperture device image (Debian armmp kernel, initramfs with the app,
# libcamera and the vimc camera) on qemu-system-arm -M virt: the app comes up on the screen
# (800x480; touch by clicking), this terminal is the device's console (a root shell).
#   ./boot [DISPLAY]   DISPLAY: {default_display} (default; Debian: qemu-system-arm and qemu-system-gui),
#                      sdl, vnc=127.0.0.1:1 (then a VNC viewer on port 5901), none
# End it with `poweroff -f` in the shell, or Ctrl-A x.
here=$(cd "$(dirname "$0")" && pwd)
exec {line}
"""


class Guest:
    """A running emulated device; use as a context manager (the guest is always stopped)."""

    def __init__(self, image, log, share=None, vimc=True, app=False, display="none"):
        self._dir = tempfile.mkdtemp(prefix="aperture-qmp-")
        self.qmp_path = os.path.join(self._dir, "qmp.sock")
        self._args = qemu_args(image, share, self.qmp_path, display, vimc, app)
        self._log = open(log, "wb")
        self._buf = ""
        self._seen = 0
        self._cond = threading.Condition()
        self._qmp = None
        self._eof = False
        self._proc = None
        self.started = None
        # When the guest's ready marker arrived (monotonic clock).
        self.ready_at = None

    def __enter__(self):
        self.started = time.monotonic()
        self._proc = subprocess.Popen(self._args, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                      stderr=subprocess.STDOUT, start_new_session=True)
        threading.Thread(target=self._read, daemon=True).start()
        return self

    def __exit__(self, *exc):
        self.stop()
        self._log.close()
        try:
            os.unlink(self.qmp_path)
        except FileNotFoundError:
            pass
        os.rmdir(self._dir)

    def _read(self):
        fd = self._proc.stdout.fileno()
        text = codecs.getincrementaldecoder("utf-8")(errors="replace")
        while True:
            chunk = os.read(fd, 65536)
            if not chunk:
                break
            self._log.write(chunk)
            self._log.flush()
            with self._cond:
                self._buf += text.decode(chunk).replace("\r", "")
                if self.ready_at is None and READY in self._buf[-len(chunk) - len(READY):]:
                    self.ready_at = time.monotonic()
                self._cond.notify_all()
        self._proc.wait()
        with self._cond:
            self._eof = True
            self._cond.notify_all()

    def _wait(self, step, test, timeout):
        """Waits until test(buffer) is not None, the deadline or qemu's exit."""
        deadline = time.monotonic() + timeout
        with self._cond:
            while True:
                found = test(self._buf)
                if found is not None:
                    return found
                if self._eof:
                    raise GuestError(step, f"qemu exited (status {self._proc.returncode}); see the console log")
                left = deadline - time.monotonic()
                if left <= 0:
                    self.kill()
                    raise GuestError(step, f"no answer within {timeout:.0f} s; see the console log")
                self._cond.wait(min(left, 0.5))

    def wait_ready(self, timeout=120):
        """Waits for the guest's /init to be ready for commands; returns the seconds it took."""
        def ready(buf):
            i = buf.find(READY, self._seen)
            return None if i < 0 else i + len(READY)
        self._seen = self._wait("boot", ready, timeout)
        return (self.ready_at or time.monotonic()) - self.started

    def run(self, command, timeout, step=None, output=None):
        """Runs one shell command in the guest (working directory: the shared folder) and
        returns (exit status, output). `output(text)` also gets the output as it arrives."""
        step = step or command.split()[0]
        if "\n" in command:
            raise GuestError(step, "a command must be one line")
        start = self._seen
        self._proc.stdin.write(command.encode() + b"\n")
        self._proc.stdin.flush()
        shown = [start]

        def done(buf):
            m = RC.search(buf, start)
            if output is not None:
                # Up to the marker, or to a marker's first byte that may still be arriving.
                end = m.start() if m else buf.find("\x1e", shown[0])
                end = len(buf) if end < 0 else end
                if end > shown[0]:
                    output(buf[shown[0]:end])
                    shown[0] = end
            return m
        m = self._wait(step, done, timeout)
        self._seen = m.end()
        return int(m.group(1)), self._buf[start:m.start()]

    def check(self, command, timeout, step=None):
        """Runs a command that must succeed; returns its output."""
        rc, out = self.run(command, timeout, step)
        if rc != 0:
            tail = "\n".join(out.strip().splitlines()[-20:])
            raise GuestError(step or command.split()[0], f"`{command}` exited {rc}:\n{tail}")
        return out

    def qmp(self, execute, **arguments):
        """One QMP command; returns its "return" value."""
        if self._qmp is None:
            s = socket.socket(socket.AF_UNIX)
            s.settimeout(30)
            s.connect(self.qmp_path)
            self._qmp = s.makefile("rw")
            json.loads(self._qmp.readline())  # the greeting
            self._qmp_call("qmp_capabilities")
        return self._qmp_call(execute, **arguments)

    def _qmp_call(self, execute, **arguments):
        msg = {"execute": execute}
        if arguments:
            msg["arguments"] = arguments
        self._qmp.write(json.dumps(msg) + "\n")
        self._qmp.flush()
        while True:
            line = self._qmp.readline()
            if not line:
                raise GuestError("qmp", f"QEMU closed the QMP socket during {execute}")
            reply = json.loads(line)
            if "return" in reply:
                return reply["return"]
            if "error" in reply:
                raise GuestError("qmp", f"{execute}: {reply['error'].get('desc', reply['error'])}")

    def screendump(self, path):
        """Writes the screen as a binary PPM (QEMU's exact pixels) to `path`."""
        self.qmp("screendump", filename=str(Path(path).resolve()))

    def touch(self, x, y, down):
        """Moves the tablet to screen pixel (x, y) and presses or releases it."""
        ax = round(x * TABLET_MAX / (SCREEN[0] - 1))
        ay = round(y * TABLET_MAX / (SCREEN[1] - 1))
        self.qmp("input-send-event", events=[
            {"type": "abs", "data": {"axis": "x", "value": ax}},
            {"type": "abs", "data": {"axis": "y", "value": ay}},
            {"type": "btn", "data": {"button": "left", "down": down}}])

    def poweroff(self, timeout=15):
        """Asks the guest to power off; kills it when it has not within `timeout`."""
        if self._proc.poll() is None:
            try:
                self._proc.stdin.write(b"poweroff -f\n")
                self._proc.stdin.flush()
                self._proc.wait(timeout)
            except (BrokenPipeError, subprocess.TimeoutExpired):
                pass
        self.stop()

    def stop(self):
        """Stops qemu now if it still runs."""
        if self._proc is not None and self._proc.poll() is None:
            self.kill()

    def kill(self):
        try:
            os.killpg(self._proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        self._proc.wait()


def quote(argv):
    """One guest shell command line from an argument list."""
    return shlex.join(argv)
