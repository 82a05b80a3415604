"""The release artefacts: the abi3 manylinux wheel installs into a fresh venv with no Rust
toolchain on the PATH and works there, on CPythons other than the one running the tests;
the sdist holds what a source build needs.

The wheel is ``$LIDAR2D_WHEEL`` (CI builds it; then a missing or stale wheel fails) or the
newest one in ``dist/`` (skipped when absent or built from other sources). Build them with
``maturin build --release --compatibility manylinux2014 --zig --out dist`` and
``maturin sdist --out dist``.
"""

from __future__ import annotations

import base64
import hashlib
import os
import shutil
import subprocess
import sys
import tarfile
import zipfile
from functools import cache
from pathlib import Path

import pytest

import lidar2d

REPO = Path(__file__).resolve().parents[1]


def _wheel_is_current(wheel: Path) -> bool:
    """The wheel's Python files are those of the source tree (RECORD hashes)."""
    with zipfile.ZipFile(wheel) as z:
        record = next(n for n in z.namelist() if n.endswith(".dist-info/RECORD"))
        rows = [line.split(",") for line in z.read(record).decode().splitlines()]
    for name, digest, _ in rows:
        if name.startswith("lidar2d/") and name.endswith(".py"):
            source = REPO / "python" / name
            if not source.is_file():
                return False
            ours = base64.urlsafe_b64encode(hashlib.sha256(source.read_bytes()).digest()).rstrip(b"=").decode()
            if digest != f"sha256={ours}":
                return False
    return True


@cache
def _wheel() -> Path:
    given = os.environ.get("LIDAR2D_WHEEL")
    if given:
        wheel = Path(given)
        assert wheel.is_file(), f"LIDAR2D_WHEEL={given} does not exist"
        assert _wheel_is_current(wheel), f"{wheel} was built from other sources than {REPO}"
        return wheel
    found = sorted((REPO / "dist").glob("lidar2d-*.whl"), key=lambda p: p.stat().st_mtime)
    if not found:
        pytest.skip("no wheel in dist/: build one with maturin build --release --compatibility manylinux2014 --zig --out dist")
    if not _wheel_is_current(found[-1]):
        pytest.skip(f"{found[-1].name} in dist/ was built from other sources: rebuild it")
    return found[-1]


def test_wheel_is_abi3_manylinux_and_small() -> None:
    wheel = _wheel()
    name = wheel.name
    assert f"lidar2d-{lidar2d.__version__}-cp310-abi3-" in name, name
    assert "manylinux2014_x86_64" in name or "manylinux_2_17_x86_64" in name, name
    with zipfile.ZipFile(wheel) as z:
        names = z.namelist()
    assert any(n.startswith("lidar2d/_core") and n.endswith(".abi3.so") for n in names), names
    assert "lidar2d/sim/scenarios/paper.toml" in names and "lidar2d/_core.pyi" in names
    assert not any(n.startswith(("tests/", "rust/", "target/")) for n in names)
    assert wheel.stat().st_size < 5_000_000
    pytest.importorskip("auditwheel")  # in the test extra; an independent check of maturin's tags
    out = subprocess.run([sys.executable, "-m", "auditwheel", "show", str(wheel)], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert "manylinux_2_17_x86_64" in " ".join(out.stdout.split()), out.stdout


def _version_of(python: Path) -> tuple[int, int] | None:
    """(major, minor) of a CPython interpreter, or None if it is not one that runs."""
    try:
        out = subprocess.run(
            [str(python), "-c", "import platform, sys; print(platform.python_implementation(), *sys.version_info[:2])"],
            capture_output=True, text=True, timeout=30,
        )
    except (OSError, subprocess.TimeoutExpired):
        return None
    parts = out.stdout.split()
    if out.returncode != 0 or len(parts) != 3 or parts[0] != "CPython":
        return None
    return int(parts[1]), int(parts[2])


@cache
def _other_cpythons() -> dict[tuple[int, int], Path]:
    """One interpreter per CPython minor version >= 3.10 other than the running one, from
    pyenv (``$PYENV_ROOT`` or ``~/.pyenv``) and the PATH."""
    candidates: list[Path] = []
    pyenv = Path(os.environ.get("PYENV_ROOT", Path.home() / ".pyenv")) / "versions"
    candidates += sorted(pyenv.glob("*/bin/python3")) if pyenv.is_dir() else []
    for minor in range(10, 20):
        found = shutil.which(f"python3.{minor}")
        candidates += [Path(found)] if found else []
    here = sys.version_info[:2]
    found_versions: dict[tuple[int, int], Path] = {}
    for python in candidates:
        version = _version_of(python)
        if version and version >= (3, 10) and version != here:
            found_versions.setdefault(version, python)
    return found_versions


def _pick(which: str) -> Path:
    versions = sorted(_other_cpythons())
    if not versions:
        pytest.skip(f"no CPython >= 3.10 other than {sys.version_info[0]}.{sys.version_info[1]} found (pyenv, PATH)")
    if which == "newest" and len(versions) == 1:
        pytest.skip(f"only one other CPython found ({versions[0]}), tested as the oldest")
    return _other_cpythons()[versions[0] if which == "oldest" else versions[-1]]


def _rust_free_path(venv: Path) -> str:
    """``venv/bin`` and the system folders, none holding a Rust toolchain."""
    dirs = [str(venv / "bin"), "/usr/bin", "/bin"]
    dirs = [d for d in dirs if not (Path(d) / "cargo").exists() and not (Path(d) / "rustc").exists()]
    path = os.pathsep.join(dirs)
    assert shutil.which("cargo", path=path) is None and shutil.which("rustc", path=path) is None
    return path


SMOKE = """
import sys
import numpy as np
import lidar2d
assert lidar2d._core.__file__.endswith(".abi3.so") and "site-packages" in lidar2d._core.__file__, lidar2d._core.__file__
log = lidar2d.Simulation(lidar2d.Scenario.paper(), seed=0).run(frames=30, progress=False)
slam = lidar2d.Slam()
for scan, odometry in zip(log.scans, log.odometry_poses):
    slam.add_scan(scan, odometry)
assert np.isfinite(slam.trajectory()).all()
points = log.scans[20].points("robot")
labels = lidar2d.euclidean_clusters(points, tolerance=0.15, min_size=3)
kinds = {d.kind for d in lidar2d.classify(points, labels, frame="robot")}
assert "wall" in kinds, kinds
try:
    lidar2d.icp([[float("nan"), 0.0]], points)
except lidar2d.InvalidInputError as exc:
    assert "source" in str(exc)
else:
    raise AssertionError("NaN accepted")
print("smoke ok", *sys.version_info[:2])
"""


@pytest.mark.parametrize("which", ["oldest", "newest"])
def test_wheel_installs_and_runs_without_rust(tmp_path: Path, which: str) -> None:
    python = _pick(which)
    wheel = _wheel()
    venv = tmp_path / "venv"
    subprocess.run([str(python), "-m", "venv", "--without-pip", str(venv)], check=True, timeout=120)
    target = venv / "bin" / "python"
    # The running interpreter's pip installs into the new venv (whose Python may have no
    # ensurepip); binaries only, so nothing can be compiled.
    install = subprocess.run(
        [sys.executable, "-m", "pip", "--python", str(target), "install", "--quiet", "--only-binary", ":all:", str(wheel)],
        capture_output=True, text=True, timeout=900,
    )
    assert install.returncode == 0, install.stderr
    env = {"PATH": _rust_free_path(venv), "HOME": str(tmp_path), "LANG": "C.UTF-8", "MPLBACKEND": "Agg"}
    run = subprocess.run([str(target), "-c", SMOKE], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stdout + run.stderr
    assert run.stdout.strip() == f"smoke ok {_version_of(python)[0]} {_version_of(python)[1]}"  # type: ignore[index]
    cli = subprocess.run(
        [str(venv / "bin" / "lidar2d"), "simulate", "--frames", "3", "--out", str(tmp_path / "sim"), "--quiet"],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600,
    )
    assert cli.returncode == 0, cli.stderr
    assert (tmp_path / "sim" / "log.npz").is_file()


def test_sdist_holds_the_sources() -> None:
    given = os.environ.get("LIDAR2D_SDIST")
    found = [Path(given)] if given else sorted((REPO / "dist").glob("lidar2d-*.tar.gz"), key=lambda p: p.stat().st_mtime)
    if not found:
        pytest.skip("no sdist in dist/: build one with maturin sdist --out dist")
    with tarfile.open(found[-1]) as tar:
        names = {n.split("/", 1)[1] for n in tar.getnames() if "/" in n}
    needed = {
        "pyproject.toml", "Cargo.toml", "Cargo.lock", "README.md", "LICENSE",
        "rust/core/Cargo.toml", "rust/core/src/lib.rs", "rust/python/Cargo.toml", "rust/python/src/lib.rs",
        "python/lidar2d/__init__.py", "python/lidar2d/_core.pyi", "python/lidar2d/sim/scenarios/paper.toml",
    }
    assert needed <= names, sorted(needed - names)
    assert not any(n.startswith(("target/", ".venv/", "dist/")) for n in names)
