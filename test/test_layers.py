"""The layering is a test: every arrow points down (docs/architecture.md).

* the import-linter contracts of ``.importlinter`` (one-way layers core <- plant | thermal <-
  controller <- closed loop <- analysis <- fleet <- ROS <- CLI, plant and thermal independent, rclpy
  only in the ROS layer) hold;
* no module imports one of the project's modules inside a function (imports at the top;
  only rclpy and matplotlib may be lazy), so an import cycle cannot hide;
* importing every module below the ROS layer, and the ``clutch`` CLI, never imports rclpy
  (the modules are discovered, so a new one cannot be forgotten).
"""

from __future__ import annotations

import ast
import pkgutil
import subprocess
import sys
from pathlib import Path

from importlinter import cli as importlinter_cli

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("clutch_core", "clutch_plant", "clutch_thermal", "clutch_tcu", "clutch_sim",
            "clutch_analysis", "clutch_fleet", "clutch_ros", "clutch_cli")
BELOW_ROS = PACKAGES[:7]


def _modules(packages):
    mods = []
    for pkg in packages:
        mods.append(pkg)
        mods += [info.name for info in pkgutil.walk_packages([str(ROOT / pkg)], prefix=f"{pkg}.")]
    return sorted(mods)


def _function_level_project_imports(path: Path, root: Path = ROOT) -> list[str]:
    tree = ast.parse(path.read_text(), str(path))
    bad = []
    for fn in ast.walk(tree):
        if not isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
            continue
        for node in ast.walk(fn):
            if isinstance(node, ast.ImportFrom):
                names = ["." * node.level + (node.module or "")]
            elif isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            else:
                continue
            for name in names:
                if name.startswith(".") or name.split(".")[0] in PACKAGES:
                    bad.append(f"{path.relative_to(root)}:{node.lineno}: {name}")
    return bad


def test_import_linter_contracts_are_kept():
    rc = importlinter_cli.lint_imports(config_filename=str(ROOT / ".importlinter"), no_cache=True)
    assert rc == 0, "lint-imports: a contract of .importlinter is broken (run .venv/bin/lint-imports)"


def test_no_project_import_inside_a_function():
    bad = [hit for pkg in PACKAGES for f in sorted((ROOT / pkg).rglob("*.py"))
           for hit in _function_level_project_imports(f)]
    assert bad == []


def test_the_ast_check_sees_a_function_level_import(tmp_path):
    f = tmp_path / "probe.py"
    f.write_text("import numpy\n\ndef f():\n    import matplotlib\n    from clutch_plant import plant\n    return plant\n")
    assert _function_level_project_imports(f, tmp_path) == ["probe.py:5: clutch_plant"]


def test_discovery_finds_the_modules():
    mods = set(_modules(BELOW_ROS))
    assert {"clutch_plant.plant", "clutch_thermal.fe", "clutch_tcu.mmpc", "clutch_sim.simulator",
            "clutch_analysis.diagnose", "clutch_core.interface"} <= mods


def test_nothing_below_the_ros_layer_nor_the_cli_imports_rclpy():
    mods = _modules(BELOW_ROS) + ["clutch_cli.main"]
    code = (
        "import importlib, sys\n"
        f"mods = {mods!r}\n"
        "bad = []\n"
        "for m in mods:\n"
        "    importlib.import_module(m)\n"
        "    if 'rclpy' in sys.modules:\n"
        "        bad.append(m); break\n"
        "print(','.join(bad))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT)
    assert out.stdout.strip() == "", f"{out.stdout.strip()} imported rclpy"
