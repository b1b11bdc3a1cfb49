"""The model packages are usable without ROS: importing them never imports rclpy.

Every module of the four packages is checked (discovered, so a new module cannot be
forgotten), except the ROS adapters: ``*_node.py`` modules and ``clutch_tcu.ros``.
"""

import pkgutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ["clutch_plant", "clutch_thermal", "clutch_tcu", "clutch_analysis"]


def _model_modules():
    mods = []
    for pkg in PACKAGES:
        mods.append(pkg)
        for info in pkgutil.walk_packages([str(ROOT / pkg)], prefix=f"{pkg}."):
            name = info.name
            if name.endswith("_node") or name.startswith("clutch_tcu.ros"):
                continue
            mods.append(name)
    return sorted(mods)


MODEL_MODULES = _model_modules()


def test_discovery_finds_the_model_modules():
    assert {"clutch_plant.plant", "clutch_thermal.fe", "clutch_tcu.mmpc"} <= set(MODEL_MODULES)


def test_importing_model_packages_does_not_import_rclpy():
    code = (
        "import importlib, sys\n"
        f"mods = {MODEL_MODULES!r}\n"
        "bad = []\n"
        "for m in mods:\n"
        "    importlib.import_module(m)\n"
        "    if 'rclpy' in sys.modules:\n"
        "        bad.append(m); break\n"
        "print(','.join(bad))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=ROOT)
    assert out.stdout.strip() == "", f"{out.stdout.strip()} imported rclpy"
