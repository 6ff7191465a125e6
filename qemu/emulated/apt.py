"""Debian packages through apt: versions from the machine's package lists, .debs downloaded with
`apt-get download` (so from whatever sources the machine has configured) and unpacked with
`dpkg -x`. Nothing here installs anything or needs root, except `apt-get update` when the
lists are too old for a download."""

import os
import re
import subprocess
from pathlib import Path


# A binary cache of the package lists, so each apt call does not parse them again (Debian's
# container images turn apt's own cache off). apt rebuilds it when the lists change.
_PKGCACHE = Path(__file__).resolve().parents[2] / "target" / "device" / "apt-pkgcache.bin"


def _apt(tool, *args):
    _PKGCACHE.parent.mkdir(parents=True, exist_ok=True)
    return [tool, "-o", f"Dir::Cache::pkgcache={_PKGCACHE}", *args]


class AptError(Exception):
    """An apt or dpkg step failed; the message says which and why."""


def _run(args, **kw):
    try:
        return subprocess.run(args, check=True, capture_output=True, text=True, **kw).stdout
    except FileNotFoundError as e:
        raise AptError(f"{args[0]} not found (run cross/setup)") from e
    except subprocess.CalledProcessError as e:
        detail = (e.stderr or e.stdout or "").strip().splitlines()
        raise AptError(f"{' '.join(args)} failed: {detail[-1] if detail else 'exit ' + str(e.returncode)}") from e


def candidate(package):
    """The version apt would install of `package` (`name` or `name:arch`)."""
    out = _run(_apt("apt-cache", "policy", package))
    m = re.search(r"^\s*Candidate:\s*(\S+)", out, re.M)
    if not m or m.group(1) == "(none)":
        raise AptError(f"no candidate version of {package} in the apt lists (apt-get update?)")
    return m.group(1)


def installed(package):
    """The installed version of `package`, or None."""
    try:
        out = _run(["dpkg-query", "-W", "-f=${Status} ${Version}", package])
    except AptError:
        return None
    status, _, version = out.rpartition(" ")
    return version if status == "install ok installed" else None


def depends(package):
    """Names of the packages `package` depends on (first alternative of each)."""
    out = _run(_apt("apt-cache", "depends", "--no-recommends", "--no-suggests", "--no-conflicts",
                    "--no-breaks", "--no-replaces", "--no-enhances", package))
    return [m.group(1).strip("<>").split(":")[0]
            for m in re.finditer(r"^\s+\|?Depends:\s*(\S+)", out, re.M)]


def download(specs, dest):
    """Downloads `name[:arch]=version` packages into `dest`; returns their .deb paths in order.

    When the lists name a version the mirror no longer has, the lists are refreshed once
    (needs root) and the download tried again."""
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    # apt drops privileges to _apt for downloads; a directory it can write avoids a warning.
    os.chmod(dest, 0o777)

    def fetch():
        _run(_apt("apt-get", "download", "-q", *specs), cwd=dest)

    try:
        fetch()
    except AptError:
        if os.geteuid() != 0:
            raise
        _run(["apt-get", "update", "-q"])
        fetch()
    debs = []
    for spec in specs:
        name, _, version = spec.partition("=")
        name, _, arch = name.partition(":")
        # apt names the file name_version_arch.deb with the epoch's colon escaped.
        found = sorted(dest.glob(f"{name}_{version.replace(':', '%3a')}_*.deb"))
        if not found:
            raise AptError(f"apt-get download {spec}: no .deb in {dest}")
        debs.append(found[0])
    return debs


def extract(deb, dest):
    """Unpacks the files of a .deb into `dest` (dpkg -x: no scripts run)."""
    Path(dest).mkdir(parents=True, exist_ok=True)
    _run(["dpkg-deb", "-x", str(deb), str(dest)])


def _distribution_suite(suite, codename):
    return suite == codename or suite.startswith(codename + "-")


def source_entries(etc=Path("/etc/apt"), codename=None):
    """deb-src entries (deb822) for this machine's own distribution, derived from its configured
    `deb` entries (sources.list.d/*.sources and the one-line sources.list / *.list): the same
    URIs, suites, components and keys, with only the suites of this release (third-party
    repositories often publish no sources)."""
    if codename is None:
        fields = dict(line.rstrip().split("=", 1) for line in open("/etc/os-release") if "=" in line)
        codename = fields.get("VERSION_CODENAME", "").strip('"')
    stanzas = []
    for path in sorted((etc / "sources.list.d").glob("*.sources")):
        for block in re.split(r"\n\s*\n", path.read_text()):
            lines = [ln for ln in block.splitlines() if not ln.lstrip().startswith("#")]
            field = {}
            for ln in lines:
                if ln and not ln[0].isspace() and ":" in ln:
                    k, v = ln.split(":", 1)
                    field[k.strip().lower()] = v.strip()
            if "deb" not in field.get("types", "").split() or field.get("enabled", "yes").lower() == "no":
                continue
            suites = [s for s in field.get("suites", "").split() if _distribution_suite(s, codename)]
            if not suites:
                continue
            out = []
            for ln in lines:
                key = ln.split(":", 1)[0].strip().lower() if ln and not ln[0].isspace() else None
                out.append("Types: deb-src" if key == "types" else
                           f"Suites: {' '.join(suites)}" if key == "suites" else ln)
            stanzas.append("\n".join(out))
    one_line = [etc / "sources.list", *sorted((etc / "sources.list.d").glob("*.list"))]
    for path in (p for p in one_line if p.exists()):
        for ln in path.read_text().splitlines():
            m = re.match(r"\s*deb\s+(\[[^\]]*\]\s+)?(\S+)\s+(\S+)\s+(.*)", ln)
            if not m or not _distribution_suite(m.group(3), codename):
                continue
            opts = dict(o.split("=", 1) for o in (m.group(1) or "").strip("[] \t").split() if "=" in o)
            stanza = [f"Types: deb-src", f"URIs: {m.group(2)}", f"Suites: {m.group(3)}",
                      f"Components: {m.group(4).split('#')[0].strip()}"]
            if "signed-by" in opts:
                stanza.append(f"Signed-By: {opts['signed-by']}")
            stanzas.append("\n".join(stanza))
    if not stanzas:
        raise AptError(f"no deb entries for {codename} in {etc}/sources.list or sources.list.d")
    return "\n\n".join(stanzas) + "\n"


def download_source(package, dest):
    """`apt-get source --download-only PACKAGE` into `dest`, with the deb-src entries of
    source_entries() in a private apt state under target/apt-source: the machine's apt
    configuration is left as it is."""
    state = _PKGCACHE.parent.parent / "apt-source"
    (state / "lists/partial").mkdir(parents=True, exist_ok=True)
    (state / "sources.list.d").mkdir(exist_ok=True)
    (state / "sources.list.d/derived.sources").write_text(source_entries())
    os.chmod(state / "lists/partial", 0o777)
    opts = ["-o", "Dir::Etc::SourceList=/dev/null", "-o", f"Dir::Etc::SourceParts={state / 'sources.list.d'}",
            "-o", f"Dir::State::Lists={state / 'lists'}", "-o", f"Dir::Cache::pkgcache={state / 'pkgcache.bin'}",
            "-o", f"Dir::Cache::srcpkgcache={state / 'srcpkgcache.bin'}"]
    _run(["apt-get", *opts, "update", "-q"])
    Path(dest).mkdir(parents=True, exist_ok=True)
    os.chmod(dest, 0o777)
    _run(["apt-get", *opts, "source", "--download-only", "-q", package], cwd=dest)


if __name__ == "__main__":
    # python3 qemu/emulated/apt.py source PACKAGE DIR  (for the shell scripts, qemu/count)
    import sys
    if len(sys.argv) != 4 or sys.argv[1] != "source":
        sys.exit("usage: apt.py source PACKAGE DIR")
    try:
        download_source(sys.argv[2], sys.argv[3])
    except AptError as e:
        sys.exit(f"error: {e}")
