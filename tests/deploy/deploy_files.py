"""Helpers of the deployment tests: the systemd units' command lines as systemd would run them,
their environment files, and the project's wheel built from a fresh clone and installed into a
new virtual environment without the network. (Imported by tests/netns too.)"""

from __future__ import annotations

import base64
import csv
import hashlib
import io
import re
import shlex
import subprocess
import sys
import zipfile
from importlib import metadata
from pathlib import Path

from packaging.requirements import Requirement

ROOT = Path(__file__).resolve().parents[2]
SYSTEMD = ROOT / "compose" / "systemd"
PROJECT = "cross-qcbr"
#: Where docs/deployment.md installs things, which the units name.
INSTALLED_CROSS = "/opt/cross/bin/cross"
ETC = "/etc/cross"


def unit_settings(text: str) -> dict[str, dict[str, list[str]]]:
    """A unit file's settings by section and key (a key may repeat), continuation lines joined."""
    sections: dict[str, dict[str, list[str]]] = {}
    current: dict[str, list[str]] = {}
    for line in text.replace("\\\n", " ").splitlines():
        line = line.strip()
        if not line or line[0] in "#;":
            continue
        if line.startswith("[") and line.endswith("]"):
            current = sections.setdefault(line[1:-1], {})
            continue
        key, _, value = line.partition("=")
        current.setdefault(key.strip(), []).append(value.strip())
    return sections


def env_file(path: Path) -> dict[str, str]:
    """The variables of a systemd environment file (``KEY=VALUE`` lines, ``#`` comments)."""
    pairs = (line.split("=", 1) for line in path.read_text().splitlines() if line.strip() and not line.startswith("#"))
    return {key.strip(): value.strip() for key, value in pairs}


def _specifiers(text: str, instance: str, logs_dir: str) -> str:
    known = {"i": instance, "L": logs_dir, "%": "%"}

    def one(match: re.Match) -> str:
        if match.group(1) not in known:
            raise ValueError(f"specifier %{match.group(1)} is not one these tests know")
        return known[match.group(1)]

    return re.sub(r"%(.)", one, text)


def exec_start(unit: Path, instance: str, env: dict[str, str], paths: dict[str, str], logs_dir: str) -> list[str]:
    """The argv of ``unit``'s ExecStart for ``instance``, as systemd builds it: specifiers (``%i``,
    ``%L``) replaced, the line split into words with its quotes removed (whole-word quotes, which
    shlex reads the same way), then ``${VAR}`` replaced from ``env`` in each word. ``paths`` maps
    the installed paths the unit names (e.g. ``/opt/cross/bin/cross``) to this machine's."""
    [line] = unit_settings(unit.read_text())["Service"]["ExecStart"]
    for installed, here in paths.items():
        line = line.replace(installed, here)
    words = shlex.split(_specifiers(line, instance, logs_dir))
    return [re.sub(r"\$\{(\w+)\}", lambda m: env[m.group(1)], word) for word in words]


# --- the wheel, from a fresh clone, into a new virtual environment ---------------------------


def fresh_clone(dest: Path) -> Path:
    """A clone of this repository's HEAD at ``dest`` (what a user gets, nothing untracked)."""
    subprocess.run(["git", "clone", "--quiet", str(ROOT), str(dest)], check=True, timeout=120,
                   capture_output=True)
    return dest


def build_wheel(source: Path, out: Path) -> Path:
    """The project's wheel, built from ``source`` the way docs/deployment.md builds it."""
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "-w", str(out), str(source)],
                   check=True, timeout=300, capture_output=True)
    [wheel] = out.glob("cross_qcbr-*.whl")
    return wheel


def _requirements(dist: metadata.Distribution) -> list[str]:
    names = []
    for text in dist.requires or []:
        req = Requirement(text)
        if req.marker is None or req.marker.evaluate({"extra": ""}):
            names.append(req.name)
    return names


def runtime_dependencies() -> list[metadata.Distribution]:
    """The installed distributions the project needs at run time, its dependencies' included."""
    found: dict[str, metadata.Distribution] = {}
    todo = _requirements(metadata.distribution(PROJECT))
    while todo:
        name = todo.pop()
        dist = metadata.distribution(name)
        key = dist.metadata["Name"].lower()
        if key not in found:
            found[key] = dist
            todo += _requirements(dist)
    return list(found.values())


def repack(dist: metadata.Distribution, out: Path) -> Path:
    """A wheel of the installed ``dist`` (its files in site-packages, its WHEEL's first tag), so a
    new environment installs it with ``pip install --no-index``: no download in a test."""
    info = next(f for f in dist.files if f.parent.name.endswith(".dist-info")).parent
    tag = next(line.split(": ", 1)[1] for line in dist.read_text("WHEEL").splitlines() if line.startswith("Tag: "))
    name = re.sub(r"[-_.]+", "_", dist.metadata["Name"])
    wheel = out / f"{name}-{dist.version}-{tag}.whl"
    base = Path(dist.locate_file(""))
    record = io.StringIO()
    rows = csv.writer(record, lineterminator="\n")
    with zipfile.ZipFile(wheel, "w", zipfile.ZIP_STORED) as archive:
        for file in dist.files:
            parts = file.parts
            if parts[0] == ".." or "__pycache__" in parts or (parts[0] == info.name and parts[-1] in
                                                              ("RECORD", "INSTALLER", "REQUESTED", "direct_url.json")):
                continue  # scripts, caches and installer records: pip makes its own
            data = (base / file).read_bytes()
            archive.writestr(file.as_posix(), data)
            digest = base64.urlsafe_b64encode(hashlib.sha256(data).digest()).rstrip(b"=").decode()
            rows.writerow([file.as_posix(), f"sha256={digest}", len(data)])
        rows.writerow([f"{info.name}/RECORD", "", ""])
        archive.writestr(f"{info.name}/RECORD", record.getvalue())
    return wheel


def venv_with(wheel: Path, venv: Path, wheels: Path) -> Path:
    """A new virtual environment at ``venv`` (no system site-packages) with ``wheel`` installed the
    way docs/deployment.md installs it on an offline robot, its dependencies from ``wheels``;
    returns its ``cross`` command."""
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True, timeout=120, capture_output=True)
    subprocess.run([str(venv / "bin" / "pip"), "install", "--quiet", "--no-index", "--find-links", str(wheels),
                    str(wheel)], check=True, timeout=300, capture_output=True)
    return venv / "bin" / "cross"
