"""The package as an installed user gets it: a wheel, imported from outside the repo."""

import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

CHECK = """
import pathlib, sys
import taiphero, taiphero.kernels, taiphero.scenarios, taiphero.reports
import taiphero.kernels.reference, taiphero.reports.tables, taiphero.app.cli
import taiphero.foraging.sim, taiphero.runs.executors, taiphero.engine.tour
from taiphero.core.config import load_scenario
assert pathlib.Path(taiphero.__file__).is_relative_to(sys.argv[1]), taiphero.__file__
assert pathlib.Path(taiphero.kernels.__file__).is_relative_to(sys.argv[1])
names = taiphero.scenarios.names()
assert {"one", "two", "three"} <= set(names), names
for n in names:
    load_scenario(n)
print("ok", len(names))
"""


@pytest.mark.slow
def test_wheel_installs_every_subpackage(tmp_path):
    dist = tmp_path / "dist"
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation",
                    "-q", "-w", str(dist), str(ROOT)], check=True, cwd=tmp_path)
    wheel = next(dist.glob("taiphero-*.whl"))
    names = zipfile.ZipFile(wheel).namelist()
    for must in ("taiphero/kernels/pheromone.py", "taiphero/scenarios/one.toml",
                 "taiphero/reports/tables.py", "taiphero/app/cli.py", "taiphero/core/config.py",
                 "taiphero/world/physics.py", "taiphero/robot/move_base.py",
                 "taiphero/engine/drive.py", "taiphero/foraging/sim.py",
                 "taiphero/runs/batch.py"):
        assert must in names, must
    assert not any(n.startswith(("kernels/", "scenarios/", "reports/", "tests/")) for n in names)
    target = tmp_path / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target",
                    str(target), str(wheel)], check=True, cwd=tmp_path)
    env = {**os.environ, "PYTHONPATH": str(target)}
    out = subprocess.run([sys.executable, "-c", CHECK, str(target)], cwd=tmp_path, env=env,
                         capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.startswith("ok")


def test_editable_install_maps_the_card_layout():
    import taiphero.kernels
    import taiphero.reports
    import taiphero.scenarios

    assert Path(taiphero.kernels.__file__).parent == ROOT / "kernels"
    assert Path(taiphero.scenarios.__file__).parent == ROOT / "scenarios"
    assert Path(taiphero.reports.__file__).parent == ROOT / "reports"


def test_no_bare_imports_of_mapped_folders():
    bad = []
    for path in ROOT.glob("**/*.py"):
        if ".venv" in path.parts or "build" in path.parts:
            continue
        for line in path.read_text().splitlines():
            s = line.strip()
            if s.startswith(("import kernels", "from kernels", "import scenarios",
                             "from scenarios", "import reports", "from reports")):
                bad.append(f"{path}: {s}")
    assert not bad, bad
