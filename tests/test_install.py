"""A normal install works away from the checkout: the wheel carries the default arm, world, interface
settings and speech model as package data, so `armcli solve` and a short session run from any folder."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest
from helpers import ROOT


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> Path:
    """A fresh venv with the wheel of this checkout installed (its dependencies seen from the test's own
    environment through a .pth file, so nothing is downloaded but the build backend)."""
    work = tmp_path_factory.mktemp("install")
    source = work / "source"  # the build writes build/ and *.egg-info: keep them out of the checkout
    source.mkdir()
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(ROOT / name, source / name)
    shutil.copytree(ROOT / "armcli", source / "armcli", ignore=shutil.ignore_patterns("__pycache__"))
    pip = [sys.executable, "-m", "pip", "--disable-pip-version-check", "-q"]
    subprocess.run([*pip, "wheel", "--no-deps", "-w", str(work / "dist"), str(source)], check=True)
    wheel = next((work / "dist").glob("armcli-*.whl"))
    venv = work / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    python = venv / "bin" / "python"
    purelib = subprocess.run(
        [str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
        check=True,
        capture_output=True,
        text=True,
    ).stdout.strip()
    (Path(purelib) / "armcli-deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    subprocess.run([*pip, "--python", str(python), "install", "--no-deps", str(wheel)], check=True)
    return venv


def run(venv: Path, *args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([str(venv / "bin" / "armcli"), *args], cwd=cwd, capture_output=True, text=True)


@pytest.mark.slow
def test_the_wheel_runs_from_outside_the_checkout(installed, tmp_path):
    where = subprocess.run(
        [str(installed / "bin" / "python"), "-c", "import armcli; print(armcli.__file__)"],
        cwd=tmp_path,
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    assert str(installed) in where and str(ROOT) not in where
    solved = run(installed, "solve", "0.6", "0.2", "0.1", "--json", cwd=tmp_path)
    assert solved.returncode == 0, solved.stderr
    assert json.loads(solved.stdout)["reachable"] is True
    for interface in ("keyboard", "joystick", "depth"):
        session = run(
            installed, "session", "-i", interface, "--trials", "1", "--time-limit", "5", "--json", cwd=tmp_path
        )
        assert session.returncode == 0, session.stderr
        assert len(json.loads(session.stdout)) == 1


#: Package registries' hosts, spelled in pieces so that this file holds none of them whole: the project
#: fetches through the tools' own configuration (pip, npm pack, apt-get), never by a registry's address.
REGISTRY_HOSTS = ["registry." + "npmjs.org", "pypi." + "org", "files." + "pythonhosted.org", "deb." + "debian.org"]


def registry_addresses(paths, root: Path = ROOT) -> list[str]:
    """``file: host`` for each file (named from ``root``) that names a registry's host."""
    found = []
    for path in paths:
        try:
            text = path.read_text(encoding="utf-8")
        except (UnicodeDecodeError, OSError):
            continue
        found += [f"{path.relative_to(root)}: {host}" for host in REGISTRY_HOSTS if host in text]
    return found


def test_no_registry_address_in_the_project(tmp_path):
    tracked = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True).stdout.split()
    assert registry_addresses([ROOT / name for name in tracked if (ROOT / name).is_file()]) == []
    # the check can fail: a Makefile that downloads by a registry's URL
    bad = tmp_path / "Makefile"
    bad.write_text("curl -o x.tgz https://" + REGISTRY_HOSTS[0] + "/kokoro-js/-/kokoro-js-1.2.1.tgz\n")
    assert registry_addresses([bad], tmp_path) == [f"Makefile: {REGISTRY_HOSTS[0]}"]
