"""The wheel carries everything: built from this checkout, installed into a fresh virtual
environment, it runs a packaged scenario and makes the gymnasium environment from a folder that
is not the checkout, finding the model and the scenarios inside the installed package.

The environment sees the system's site-packages (mujoco, numpy... are not downloaded again) and
the wheel is installed with --no-deps --no-index: no network. About 20-40 s; `-m "not wheel"`
leaves it out."""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from glovesim.paths import PROJECT_ROOT

pytestmark = [
    pytest.mark.wheel,
    pytest.mark.skipif(
        importlib.util.find_spec("hatchling") is None,
        reason="hatchling (the build backend, in the [test] extra) is not installed",
    ),
    pytest.mark.skipif(
        not (PROJECT_ROOT / "pyproject.toml").is_file(), reason="not a source checkout"
    ),
]

_TIMEOUT_S = 300


def _run(argv: list[str], cwd: Path) -> subprocess.CompletedProcess[str]:
    # No PYTHONPATH: the installed package must stand on its own.
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env.setdefault("MUJOCO_GL", "egl")
    result = subprocess.run(
        argv, cwd=cwd, env=env, capture_output=True, text=True, timeout=_TIMEOUT_S
    )
    assert result.returncode == 0, f"{argv} failed:\n{result.stdout}\n{result.stderr}"
    return result


@pytest.fixture(scope="module")
def wheel(tmp_path_factory: pytest.TempPathFactory) -> Path:
    dist = tmp_path_factory.mktemp("dist")
    pip = [sys.executable, "-m", "pip", "--disable-pip-version-check", "--no-input"]
    _run([*pip, "wheel", "--no-deps", "--no-build-isolation", "-w", str(dist), "."], PROJECT_ROOT)
    (built,) = dist.glob("glovesim-*.whl")
    return built


@pytest.fixture(scope="module")
def venv_python(wheel: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    venv = tmp_path_factory.mktemp("venv")
    _run([sys.executable, "-m", "venv", "--system-site-packages", str(venv)], venv)
    python = venv / ("Scripts/python.exe" if os.name == "nt" else "bin/python")
    # --force-reinstall: a glovesim in the system site (an editable checkout) must not satisfy it.
    pip = [str(python), "-m", "pip", "--disable-pip-version-check", "--no-input", "install"]
    _run([*pip, "--no-deps", "--no-index", "--force-reinstall", str(wheel)], venv)
    return python


def test_the_wheel_holds_the_model_the_objects_the_scenarios_and_the_marker(wheel: Path) -> None:
    names = set(zipfile.ZipFile(wheel).namelist())
    assets = [
        *(PROJECT_ROOT / "mjcf").rglob("*.xml"),
        *(PROJECT_ROOT / "scenarios").rglob("*.toml"),
    ]
    expected = {f"glovesim/{p.relative_to(PROJECT_ROOT).as_posix()}" for p in assets}
    assert {"glovesim/mjcf/hand.xml", "glovesim/mjcf/scene.xml"} <= expected
    assert len(expected) >= 2 + 6 + 10  # the model, the six objects, the ten scenarios
    # Data files inside the package folder (py.typed, any JSON the code reads) ship too.
    package = PROJECT_ROOT / "glovesim"
    expected |= {
        f"glovesim/{p.relative_to(package).as_posix()}"
        for p in package.rglob("*")
        if p.is_file() and p.suffix not in (".py", ".pyc") and "__pycache__" not in p.parts
    }
    assert "glovesim/py.typed" in expected
    data = {n for n in names if n.startswith("glovesim/") and not n.endswith(".py")}
    assert data == expected, sorted(data ^ expected)


def test_the_installed_package_runs_a_scenario_from_another_folder(
    venv_python: Path, tmp_path: Path
) -> None:
    where = _run(
        [str(venv_python), "-c", "import glovesim.paths as p; print(p.MJCF_DIR, p.SCENARIOS_DIR)"],
        tmp_path,
    ).stdout.split()
    venv = venv_python.parent.parent
    for folder in where:  # inside the installed package, not the checkout
        assert Path(folder).is_relative_to(venv.resolve()) or Path(folder).is_relative_to(venv)
    script = venv_python.parent / ("glovesim.exe" if os.name == "nt" else "glovesim")
    version = _run([str(script), "--version"], tmp_path).stdout
    assert version.startswith("glovesim ")
    listing = _run([str(script), "scenarios", "--json"], tmp_path).stdout
    assert {"power", "paper/power"} <= {entry["name"] for entry in json.loads(listing)}
    result = json.loads(_run([str(script), "run", "precision", "--json"], tmp_path).stdout)
    assert result["scenario"] == "precision" and result["success"] is True
    assert list(tmp_path.iterdir()) == []  # nothing written where it ran


def test_the_installed_package_makes_the_environment(venv_python: Path, tmp_path: Path) -> None:
    code = (
        "import gymnasium as gym, numpy as np, glovesim, glovesim.envs\n"
        "env = gym.make('glovesim/Grasp-v0')\n"
        "observation, info = env.reset(seed=0)\n"
        "observation, reward, terminated, truncated, info = env.step(env.action_space.sample())\n"
        "assert np.all(np.isfinite(observation))\n"
        "print(glovesim.__file__)\n"
    )
    printed = _run([str(venv_python), "-c", code], tmp_path).stdout.strip().splitlines()[-1]
    assert Path(printed).is_relative_to(venv_python.parent.parent)
