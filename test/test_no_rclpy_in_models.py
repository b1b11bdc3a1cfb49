"""The model packages are usable without ROS: importing them never imports rclpy."""

import subprocess
import sys

import pytest

MODEL_MODULES = [
    "clutch_plant", "clutch_plant.config", "clutch_thermal", "clutch_tcu",
    "clutch_tcu.interface", "clutch_tcu.cli", "clutch_analysis",
    # plant helper (issue #2)
    "clutch_plant.params", "clutch_plant.clutch_model", "clutch_plant.plant", "clutch_plant.lumped_thermal", "clutch_plant.scenario", "clutch_plant.simulator", "clutch_plant.simulate_cli", "clutch_tcu.references", "clutch_tcu.baseline", "clutch_tcu.controllers", "clutch_analysis.metrics", "clutch_analysis.figures",
]


@pytest.mark.parametrize("module", MODEL_MODULES)
def test_importing_model_package_does_not_import_rclpy(module):
    code = (
        "import importlib, sys\n"
        f"importlib.import_module({module!r})\n"
        "bad = sorted(m for m in sys.modules if m == 'rclpy' or m.startswith('rclpy.'))\n"
        "print(','.join(bad))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "", f"{module} imported {out.stdout.strip()}"
