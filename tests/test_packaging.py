"""The wheel installs one top-level import name, rheoframe, with models and protocols."""

import subprocess
import sys
import venv
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_wheel_installs_rheoframe_only(tmp_path):
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation",
                    "-q", "-w", str(tmp_path), str(ROOT)], check=True)
    (wheel,) = tmp_path.glob("rheoframe-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    assert {n.split("/")[0] for n in names} == {"rheoframe", wheel.name.split("-")[0]
                                                + "-" + wheel.name.split("-")[1]
                                                + ".dist-info"}
    assert "rheoframe/models/tissue.py" in names and "rheoframe/protocols/startup.py" in names
    env_dir = tmp_path / "fresh"
    venv.create(env_dir, system_site_packages=True, with_pip=True)
    py = env_dir / "bin" / "python"
    subprocess.run([py, "-m", "pip", "install", "-q", "--no-deps", "--no-index", str(wheel)],
                   check=True)
    code = ("import rheoframe.models, rheoframe.protocols, rheoframe.models.tissue as t;"
            "print(t.__file__)")
    out = subprocess.run([py, "-c", code], capture_output=True, text=True, check=True,
                         cwd=tmp_path).stdout
    assert str(env_dir) in out
