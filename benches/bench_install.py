"""What installing the wheel costs: its size, the pip install time and the import time, per
CPython, each in a fresh venv.

    python benches/bench_install.py dist/lidar2d-*.whl --python /path/to/python3.10 ... [--runs 15]

Import time is the median wall time of ``python -c "import lidar2d"`` minus that of
``python -c "import numpy"`` (lidar2d's own cost, numpy being a dependency every user
already pays for), and, for the command line, ``lidar2d --help``. A fresh interpreter per
run, so nothing is cached in the process; the OS file cache is warm after the first run.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def _median_seconds(cmd: list[str], runs: int) -> float:
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, capture_output=True)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def measure(wheel: Path, python: Path, runs: int) -> dict[str, float | str]:
    with tempfile.TemporaryDirectory() as tmp:
        venv = Path(tmp) / "venv"
        subprocess.run([str(python), "-m", "venv", "--without-pip", str(venv)], check=True)
        py = venv / "bin" / "python"
        version = subprocess.run([str(py), "-c", "import sys; print('%d.%d.%d' % sys.version_info[:3])"],
                                 check=True, capture_output=True, text=True).stdout.strip()
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "pip", "--python", str(py), "install", "--quiet",
                        "--only-binary", ":all:", str(wheel)], check=True)
        install = time.perf_counter() - t0
        numpy = _median_seconds([str(py), "-c", "import numpy"], runs)
        lidar2d = _median_seconds([str(py), "-c", "import lidar2d"], runs)
        cli = _median_seconds([str(venv / "bin" / "lidar2d"), "--help"], runs)
    return {"python": version, "install_s": install, "import_s": lidar2d - numpy, "import_total_s": lidar2d, "cli_help_s": cli}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("wheel", type=Path)
    parser.add_argument("--python", type=Path, nargs="+", default=[Path(sys.executable)])
    parser.add_argument("--runs", type=int, default=15)
    args = parser.parse_args()
    print(f"wheel {args.wheel.name}: {args.wheel.stat().st_size / 1e3:.0f} kB")
    print("| CPython | pip install (s, warm cache) | import lidar2d (s, beyond numpy) | import, total (s) | lidar2d --help (s) |")
    print("|---|---|---|---|---|")
    for python in args.python:
        r = measure(args.wheel, python, args.runs)
        print(f"| {r['python']} | {r['install_s']:.1f} | {r['import_s']:.2f} | {r['import_total_s']:.2f} | {r['cli_help_s']:.2f} |")


if __name__ == "__main__":
    main()
