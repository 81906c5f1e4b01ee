"""The distribution installs under one namespace: in a throw-away venv, next to the PyPI
distributions python-daemon, config and dbc (whose import names the project's folders carry),
every module of the project imports, and so do theirs.

Offline (the test may run where there is no network, inside user-mode Linux): the three
wheels and setuptools come from ``.venv/wheelhouse``, which ``scripts/bootstrap`` downloads;
the project's wheel is built from a copy of the source with pip, build requirements from the
wheelhouse; numpy, cantools and the other dependencies are the project venv's, reached by a
path line in a ``.pth`` file (a path line adds a directory, it does not run the editable
install's finder there). Without the wheelhouse the test fails: it never skips.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
WHEELHOUSE = Path(sys.prefix) / "wheelhouse"
FOLDERS = ("config", "daemon", "dbc", "diagnostics", "offline", "plant_emulator", "rig")
NEIGHBOURS = ("python-daemon", "config", "dbc")

PROBE = r"""
import importlib, json, pkgutil, sys
import fwid
modules = sorted(m.name for m in pkgutil.walk_packages(fwid.__path__, "fwid."))
files = {name: importlib.import_module(name).__file__ for name in modules}
import config, daemon, dbc
from fwid.config.vehicle import load_vehicle
from fwid.dbc.contract import Contract
from fwid.plant_emulator.manoeuvres import load_manoeuvre
from fwid.config.keys import published_key_ring
print(json.dumps({
    "files": files,
    "theirs": {m.__name__: m.__file__ for m in (config, daemon, dbc)},
    "daemon_context": hasattr(daemon, "DaemonContext"),
    "messages": len(Contract().messages),
    "mass": load_vehicle().body.mass,
    "fishhook": load_manoeuvre("fishhook").spec.kind,
    "test_keys": published_key_ring().test_keys,
}))
"""


def run(*command: str | Path, cwd: Path) -> str:
    done = subprocess.run([str(c) for c in command], cwd=cwd, capture_output=True, text=True,
                          timeout=600)
    assert done.returncode == 0, f"{command}\n{done.stdout}\n{done.stderr}"
    return done.stdout


@pytest.fixture(scope="module")
def installed(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict, Path]:
    """(the venv's site-packages, what the probe printed, the project's wheel)."""
    if not any(WHEELHOUSE.glob("setuptools-*.whl")):
        pytest.fail(f"{WHEELHOUSE} has no wheels: scripts/bootstrap downloads them (network)")
    tmp = tmp_path_factory.mktemp("install")
    source = tmp / "source"
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc")
    for folder in FOLDERS:
        shutil.copytree(ROOT / folder, source / folder, ignore=ignore)
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(ROOT / name, source / name)
    pip = (sys.executable, "-m", "pip", "--disable-pip-version-check", "--no-input")
    offline = ("--no-index", "--find-links", WHEELHOUSE)
    run(*pip, "wheel", "--no-deps", *offline, "--wheel-dir", tmp / "dist", source, cwd=tmp)
    (wheel,) = (tmp / "dist").glob("fwid_stability-*.whl")
    venv = tmp / "venv"
    run(sys.executable, "-m", "venv", "--without-pip", venv, cwd=tmp)
    python = venv / "bin" / "python"
    into = (*pip, "--python", python, "install", "--quiet", *offline)
    run(*into, *NEIGHBOURS, cwd=tmp)
    run(*into, "--no-deps", wheel, cwd=tmp)
    site = Path(run(python, "-I", "-c", "import sysconfig; print(sysconfig.get_path('purelib'))",
                    cwd=tmp).strip())
    (site / "project-venv-dependencies.pth").write_text(
        sysconfig.get_path("purelib") + "\n", encoding="utf-8")
    return site, json.loads(run(python, "-I", "-c", PROBE, cwd=tmp)), wheel


def test_the_wheel_has_one_top_level_package(installed):
    _, _, wheel = installed
    tops = {name.split("/")[0] for name in zipfile.ZipFile(wheel).namelist()}
    assert {t for t in tops if not t.endswith(".dist-info")} == {"fwid"}


def test_every_module_imports_from_the_installed_wheel(installed):
    site, probe, _ = installed
    files = probe["files"]
    for folder in FOLDERS:
        assert f"fwid.{folder}" in files, folder
    assert "fwid.daemon.core.controller" in files and "fwid.dbc.enums" in files
    outside = {m: f for m, f in files.items() if not Path(f).is_relative_to(site)}
    assert not outside, outside


def test_the_package_data_is_installed(installed):
    _, probe, _ = installed
    assert probe["messages"] == 13                  # the DBC (contract 2.0.0)
    assert probe["mass"] == 2402.0                  # config/vehicle.yaml
    assert probe["fishhook"] == "fishhook"          # config/manoeuvres/*.yaml
    assert probe["test_keys"]                       # config/test-keys/*.key, marked as such


def test_python_daemon_config_and_dbc_keep_their_import_names(installed):
    site, probe, _ = installed
    theirs = probe["theirs"]
    assert set(theirs) == {"config", "daemon", "dbc"}
    for name, file in theirs.items():
        assert Path(file).is_relative_to(site), (name, file)
    assert probe["daemon_context"]                  # python-daemon's, not the project's
