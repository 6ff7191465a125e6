"""The emulated device's boot image: Debian's armmp kernel for `qemu-system-arm -M virt` and an
initramfs with busybox, libcamera 0.0.3 for armhf with its IPA modules and every shared library
they need, the drivers the app uses (virtio screen, tablet and 9p, evdev, uinput) and vimc,
libcamera's virtual camera, built here for that exact kernel (Debian does not ship it).

Everything comes from Debian's packages through apt: the kernel, headers, kbuild and source
(for vimc), busybox-static, libcamera-ipa and v4l-utils (v4l2-ctl, media-ctl) with the
libraries it needs that are not installed are downloaded; the other armhf libraries are the
multiarch ones cross/setup installed. What takes time is cached under target/device, keyed by
the versions that went in, so a second build only appends the app and the scripts:
  kernel-ABI_VERSION/        vmlinuz and the selected modules (with vimc.ko)
  base-KEY.cpio              busybox, libraries, libcamera IPA, modules (KEY: a hash of versions)
"""

import fcntl
import hashlib
import json
import re
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

from . import apt
from .cpio import Archive

ROOT = Path(__file__).resolve().parents[2]
CACHE = ROOT / "target" / "device"
GUEST = ROOT / "qemu" / "guest"
MULTIARCH = "arm-linux-gnueabihf"
# Drivers /init loads, each with what it depends on (modules.dep decides).
MODULES = ["virtio_mmio", "virtio_gpu", "virtio_input", "evdev", "uinput", "9pnet_virtio", "9p", "vimc"]
# Programs from Debian's armhf packages the image carries besides busybox: V4L2 and media
# controller tools, to look at and measure the camera below libcamera.
TOOLS = {"v4l-utils": ["usr/bin/v4l2-ctl", "usr/bin/media-ctl"]}
# The screen the emulated device has (guest.py gives virtio-gpu this size).
SCREEN = (800, 480)
# kmod's depmod; /usr/sbin is not on every user's PATH.
DEPMOD = shutil.which("depmod") or "/usr/sbin/depmod"


class ImageError(Exception):
    """Building the image failed; the message says at which step."""


def say(msg):
    print(f"device image: {msg}", file=sys.stderr, flush=True)


def _sh(cmd, **kw):
    """Runs a bash pipeline (pipefail); its output only shows when it fails."""
    r = subprocess.run(["bash", "-o", "pipefail", "-c", cmd], capture_output=True, text=True, **kw)
    if r.returncode != 0:
        tail = "\n".join((r.stdout + r.stderr).strip().splitlines()[-15:])
        raise ImageError(f"`{cmd}` failed (exit {r.returncode}):\n{tail}")
    return r.stdout


@dataclass
class Kernel:
    """A cached kernel: its release name, Debian version, image and module tree."""
    abi: str
    version: str
    vmlinuz: Path
    modules: Path  # holds lib/modules/ABI


def _apt_state():
    """Changes whenever apt's lists or the installed packages do."""
    files = [Path("/var/lib/dpkg/status"), *sorted(Path("/var/lib/apt/lists").glob("*Packages*"))]
    return hashlib.sha256(" ".join(f"{f}:{f.stat().st_mtime_ns}" for f in files).encode()).hexdigest()


def resolve():
    """The packages and versions that go into the image, as apt's lists and the installed
    packages say; remembered until either changes (apt calls are slow, Debian's container
    images turn apt's cache off)."""
    memo = CACHE / "resolved.json"
    state = _apt_state()
    if memo.exists():
        r = json.loads(memo.read_text())
        if r.get("state") == state:
            return r
    image_pkg = next((d for d in apt.depends("linux-image-armmp:armhf") if d.startswith("linux-image-")), None)
    if image_pkg is None:
        raise ImageError("linux-image-armmp:armhf names no kernel package (apt-get update?)")
    abi = image_pkg[len("linux-image-"):]
    headers = f"linux-headers-{abi}"
    deps = apt.depends(f"{headers}:armhf")
    common = next((d for d in deps if d.endswith("-common")), None)
    kbuild = next((d for d in deps if d.startswith("linux-kbuild-")), None)
    if not common or not kbuild:
        raise ImageError(f"{headers}: no -common or linux-kbuild dependency in apt's lists")
    camera_pkg = next((d for d in apt.depends("libcamera-dev:armhf") if d.startswith("libcamera0")), None)
    camera = camera_pkg and apt.installed(f"{camera_pkg}:armhf")
    if not camera:
        raise ImageError("libcamera for armhf is not installed (run cross/setup)")
    # The tools and what they need that this machine has not installed for armhf.
    tools, todo = {}, list(TOOLS)
    while todo:
        name = todo.pop()
        if name in tools or (name not in TOOLS and apt.installed(f"{name}:armhf")):
            continue
        tools[name] = apt.candidate(f"{name}:armhf")
        todo += apt.depends(f"{name}:armhf")
    r = {"state": state, "image": image_pkg, "abi": abi, "kernel": apt.candidate(f"{image_pkg}:armhf"),
         "headers": headers, "common": common, "kbuild": kbuild, "source": "linux-source-" + kbuild[len("linux-kbuild-"):],
         "camera": camera, "busybox": apt.candidate("busybox-static:armhf"), "tools": tools}
    CACHE.mkdir(parents=True, exist_ok=True)
    memo.write_text(json.dumps(r, indent=1) + "\n")
    return r


def kernel(r):
    """The armmp kernel apt would install (`r`: resolve()), with vimc built for it; cached."""
    abi, version, image_pkg = r["abi"], r["kernel"], r["image"]
    out = CACHE / f"kernel-{abi}_{version}"
    k = Kernel(abi, version, out / "vmlinuz", out / "modules")
    if (out / "done").exists():
        return k

    headers, common, kbuild, source = r["headers"], r["common"], r["kbuild"], r["source"]
    work = CACHE / f"work-{abi}"
    shutil.rmtree(work, ignore_errors=True)
    say(f"downloading kernel {abi} {version} with headers, kbuild and {source} (for vimc)")
    # kbuild runs on the build machine: the host architecture's package.
    debs = apt.download([f"{image_pkg}:armhf={version}", f"{headers}:armhf={version}",
                         f"{common}={version}", f"{kbuild}={version}", f"{source}={version}"], work / "debs")
    tree = work / "root"
    for deb in debs[:4]:
        apt.extract(deb, tree)
    say(f"extracting drivers/media/test-drivers/vimc from {source}")
    vimc_dir = f"{source}/drivers/media/test-drivers/vimc"
    _sh(f"dpkg-deb --fsys-tarfile '{debs[4]}' | tar -xO ./usr/src/{source}.tar.xz | xz -dc "
        f"| tar -x -C '{work}' '{vimc_dir}'")
    kdir = tree / "usr/src" / headers
    # The headers' Makefile includes the common part by its installed path; point it here.
    mk = kdir / "Makefile"
    mk.write_text(mk.read_text().replace("include /usr/src/", f"include {tree}/usr/src/"))
    say(f"building vimc.ko for {abi}")
    _sh(f"make -C '{kdir}' M='{work / vimc_dir}' ARCH=arm CROSS_COMPILE={MULTIARCH}- "
        f"CONFIG_VIDEO_VIMC=m -j2 modules")
    moddir = tree / "lib/modules" / abi
    (moddir / "extra").mkdir(parents=True, exist_ok=True)
    shutil.copy2(work / vimc_dir / "vimc.ko", moddir / "extra/vimc.ko")
    _sh(f"{DEPMOD} -b '{tree}' {abi}")

    # Keep only the modules /init loads and what they need.
    by_name, deps_of = {}, {}
    for line in (moddir / "modules.dep").read_text().splitlines():
        path, _, rest = line.partition(":")
        name = Path(path).name.removesuffix(".ko").replace("-", "_")
        by_name[name] = path
        deps_of[path] = rest.split()
    keep = set()
    for m in MODULES:
        if m not in by_name:
            raise ImageError(f"kernel {abi} has no module {m}")
        keep.add(by_name[m])
        keep.update(deps_of[by_name[m]])
    dest = work / "out"
    dest_mods = dest / "modules/lib/modules" / abi
    for path in sorted(keep):
        (dest_mods / path).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(moddir / path, dest_mods / path)
    for f in ("modules.order", "modules.builtin", "modules.builtin.modinfo"):
        shutil.copy2(moddir / f, dest_mods / f)
    _sh(f"{DEPMOD} -b '{dest / 'modules'}' {abi}")
    shutil.copy2(tree / "boot" / f"vmlinuz-{abi}", dest / "vmlinuz")
    (dest / "done").write_text(f"{abi} {version}\n")
    shutil.rmtree(out, ignore_errors=True)
    dest.rename(out)
    shutil.rmtree(work)
    say(f"kernel cached in {out.relative_to(ROOT)}")
    return k


def _needed(path):
    """The sonames an ELF file asks the dynamic linker for."""
    out = _sh(f"{MULTIARCH}-readelf -d '{path}'")
    return re.findall(r"\(NEEDED\)\s+Shared library: \[([^\]]+)\]", out)


LIB_DIRS = [Path("/usr/lib") / MULTIARCH, Path("/lib") / MULTIARCH]


def _library_closure(roots, dirs):
    """soname -> file, searched in `dirs`, for every library `roots` need, transitively."""
    found, todo = {}, list(roots)
    while todo:
        for soname in _needed(todo.pop()):
            if soname in found:
                continue
            path = next((d / soname for d in dirs if (d / soname).exists()), None)
            if path is None:
                raise ImageError(f"armhf library {soname} not installed (cross/setup installs libcamera-dev:armhf)")
            found[soname] = path.resolve()
            todo.append(found[soname])
    return found


def base(r, k):
    """The cached initramfs part that changes only with package versions (`r`: resolve(), `k`:
    kernel()); returns its path and the sonames it holds."""
    camera, busybox = r["camera"], r["busybox"]
    ipa_tree = _unpacked("libcamera-ipa", camera)
    ipa_dir = ipa_tree / "usr/lib" / MULTIARCH / "libcamera"
    trees = {name: _unpacked(name, version) for name, version in sorted(r["tools"].items())}
    dirs = LIB_DIRS + [t / "usr/lib" / MULTIARCH for t in trees.values()]
    tools = [trees[name] / path for name, paths in TOOLS.items() for path in paths]
    roots = [Path(f"/usr/lib/{MULTIARCH}/libcamera.so.{camera.split('-')[0]}"), *tools]
    roots += [p for p in sorted(ipa_dir.iterdir()) if not p.name.endswith(".sign")]
    # What a Rust program links (libc, libm, libgcc_s, the C++ runtime libcamera uses) and
    # glibc's split-off stubs, so any test binary finds them.
    libs = _library_closure(roots, dirs)
    for extra in ("libc.so.6", "libm.so.6", "libgcc_s.so.1", "libstdc++.so.6", "libpthread.so.0",
                  "libdl.so.2", "librt.so.1", "ld-linux-armhf.so.3"):
        if extra not in libs:
            path = next((d / extra for d in dirs if (d / extra).exists()), None)
            if path is None:
                raise ImageError(f"armhf {extra} not installed (run cross/setup)")
            libs[extra] = path.resolve()
            libs.update(_library_closure([libs[extra]], dirs))
    versions = {"kernel": f"{k.abi} {k.version}", "busybox": busybox, "libcamera": camera, "tools": r["tools"],
                "libraries": {s: f"{p} {p.stat().st_size} {int(p.stat().st_mtime)}" for s, p in sorted(libs.items())}}
    key = hashlib.sha256(json.dumps(versions, sort_keys=True).encode()).hexdigest()[:12]
    path = CACHE / f"base-{key}.cpio"
    manifest = path.with_suffix(".json")
    if path.exists() and manifest.exists():
        return path, json.loads(manifest.read_text())["sonames"]

    say(f"writing the initramfs base (busybox {busybox}, libcamera {camera}, {len(libs)} libraries)")
    bb_tree = _unpacked("busybox-static", busybox)
    tmp = path.with_suffix(".part")
    with open(tmp, "wb") as f:
        a = Archive(f)
        for d in ("bin", "dev", "etc", "usr", "usr/lib", f"usr/lib/{MULTIARCH}", "usr/share"):
            a.directory(d)
        a.device("dev/console", 5, 1)
        a.symlink("lib", "usr/lib")
        a.file("bin/busybox", (bb_tree / "bin/busybox").read_bytes(), 0o755)
        a.directory("usr/bin")
        for tool in tools:
            a.file(f"usr/bin/{tool.name}", tool.read_bytes(), 0o755)
        for soname, src in sorted(libs.items()):
            a.file(f"usr/lib/{MULTIARCH}/{soname}", src.read_bytes(), 0o755)
        # Armhf programs ask for /lib/ld-linux-armhf.so.3.
        a.symlink("usr/lib/ld-linux-armhf.so.3", f"{MULTIARCH}/ld-linux-armhf.so.3")
        a.tree(ipa_dir, f"usr/lib/{MULTIARCH}/libcamera")
        a.tree(ipa_tree / "usr/share/libcamera", "usr/share/libcamera")
        a.tree(k.modules / "lib/modules", "usr/lib/modules")
        a.close()
    tmp.rename(path)
    manifest.write_text(json.dumps({"versions": versions, "sonames": sorted(libs)}, indent=1) + "\n")
    return path, sorted(libs)


def _unpacked(name, version):
    """The files of armhf package name=version, downloaded and unpacked once."""
    tree = CACHE / "pkgs" / f"{name}_{version}"
    if not (tree / ".done").exists():
        deb, = apt.download([f"{name}:armhf={version}"], CACHE / "pkgs")
        shutil.rmtree(tree, ignore_errors=True)
        apt.extract(deb, tree)
        (tree / ".done").write_text(version + "\n")
        deb.unlink()
    return tree


def placeholder():
    """A test card in the screen's format (B,G,R,X, 800x480), which device-test's screen step
    writes to /dev/fb0 and reads back: colour bars over a grey ramp, an aperture of rings."""
    path = CACHE / "placeholder-1.bgrx"
    if path.exists():
        return path.read_bytes()
    w, h = SCREEN
    bars = [(255, 255, 255), (0, 255, 255), (255, 255, 0), (0, 255, 0), (255, 0, 255), (0, 0, 255), (255, 0, 0), (0, 0, 0)]
    rows = []
    for y in range(h):
        row = bytearray()
        for x in range(w):
            dx, dy = x - w // 2, y - h // 2
            r2 = dx * dx + dy * dy
            if r2 < 150 * 150:
                # Rings every 20 px: dark and light, like an iris.
                v = 40 if (int(r2 ** 0.5) // 20) % 2 else 220
                rgb = (v, v, v)
            elif y < h * 2 // 3:
                rgb = bars[x * len(bars) // w]
            else:
                v = x * 255 // (w - 1)
                rgb = (v, v, v)
            row += bytes((rgb[2], rgb[1], rgb[0], 0))
        rows.append(bytes(row))
    data = b"".join(rows)
    path.with_suffix(".part").write_bytes(data)
    path.with_suffix(".part").rename(path)
    return data


@dataclass
class Image:
    """A bootable image: kernel and initramfs, and the kernel's release name."""
    vmlinuz: Path
    initrd: Path
    abi: str


def build(out_dir, app=None, compress=False):
    """Writes OUT_DIR/vmlinuz and OUT_DIR/initrd.img: the cached base plus the app (an ARM
    `aperture` binary, optional) and the guest scripts. `compress` gzips the initrd (smaller to
    ship, about a second slower to boot)."""
    CACHE.mkdir(parents=True, exist_ok=True)
    # Several worktrees' scripts may build at once: one builds the cache, the others wait.
    with open(CACHE / "lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        r = resolve()
        k = kernel(r)
        base_path, sonames = base(r, k)
        pixels = placeholder()
    if app is not None:
        missing = [s for s in _needed(app) if s not in sonames]
        if missing:
            raise ImageError(f"{app} needs {', '.join(missing)}, which the image lacks")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    initrd = out_dir / "initrd.img"
    with open(initrd.with_suffix(".part"), "wb") as f:
        with open(base_path, "rb") as b:
            shutil.copyfileobj(b, f)
        a = Archive(f)
        a.file("init", (GUEST / "init").read_bytes(), 0o755)
        a.directory("etc/aperture")
        a.file("etc/aperture/start", (GUEST / "start").read_bytes(), 0o755)
        a.directory("usr/bin")
        a.file("usr/bin/vimc-rate", (GUEST / "vimc-rate").read_bytes(), 0o755)
        a.directory("usr/share/aperture")
        a.file("usr/share/aperture/placeholder.bgrx", pixels)
        if app is not None:
            # Without its DWARF (the release profile keeps line tables): half the initramfs
            # otherwise, and unpacked on every boot. Symbols stay, for backtraces.
            stripped = out_dir / "aperture.stripped"
            _sh(f"{MULTIARCH}-strip --strip-debug -o '{stripped}' '{app}'")
            a.file("usr/bin/aperture", stripped.read_bytes(), 0o755)
            stripped.unlink()
        a.close()
    if compress:
        _sh(f"gzip -n -6 < '{initrd.with_suffix('.part')}' > '{initrd}' && rm '{initrd.with_suffix('.part')}'")
    else:
        initrd.with_suffix(".part").rename(initrd)
    vmlinuz = out_dir / "vmlinuz"
    shutil.copy2(k.vmlinuz, vmlinuz)
    return Image(vmlinuz, initrd, k.abi)
