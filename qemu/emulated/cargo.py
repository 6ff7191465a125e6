"""The ARM programs the emulated device runs, built by cargo for the device target."""

import json
import subprocess
import sys
from pathlib import Path

DEVICE = "thumbv7neon-unknown-linux-gnueabihf"


class BuildError(Exception):
    """cargo failed; its output went to stderr."""


def _cargo(repo, args):
    r = subprocess.run(["cargo", *args], cwd=repo, stdout=subprocess.PIPE, text=True)
    if r.returncode != 0:
        raise BuildError(f"cargo {' '.join(args)} failed in {repo} (exit {r.returncode})")
    return r.stdout


def app(repo, profile="release"):
    """Builds the device's `aperture` (release) in `repo`; returns its path."""
    _cargo(repo, ["build", "--locked", f"--{profile}", "--target", DEVICE, "--bin", "aperture"])
    return Path(repo) / "target" / DEVICE / profile / "aperture"


def device_tests(repo):
    """Builds the integration-test binary with the `device-test` feature (release, as the ARM
    suite of qemu/test) in `repo`; returns its path."""
    out = _cargo(repo, ["test", "--locked", "--release", "--target", DEVICE, "--features", "device-test",
                        "--test", "integration", "--no-run", "--message-format=json"])
    for line in out.splitlines():
        msg = json.loads(line)
        if msg.get("reason") == "compiler-artifact" and msg.get("executable") and msg["target"]["name"] == "integration":
            return Path(msg["executable"])
    print(out, file=sys.stderr)
    raise BuildError("cargo named no integration-test executable")
