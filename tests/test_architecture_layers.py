"""The layering rules of ARCHITECTURE.md, enforced on the source tree."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.add(node.module)
    return found


def _top(modules: set[str]) -> set[str]:
    return {m.split(".")[0] for m in modules}


def test_algorithms_never_import_twin_or_mujoco() -> None:
    files = sorted((ROOT / "algorithms").rglob("*.py"))
    assert files, "algorithms/ has no modules"
    offenders = {str(f.relative_to(ROOT)): sorted(_top(_imports(f)) & {"twin", "mujoco",
                                                                       "dm_control"})
                 for f in files}
    assert {k: v for k, v in offenders.items() if v} == {}


def test_sim_and_hardware_never_import_each_other() -> None:
    for here, there in (("sim", "twin.hardware"), ("hardware", "twin.sim")):
        for f in sorted((ROOT / "twin" / here).rglob("*.py")):
            bad = [m for m in _imports(f) if m == there or m.startswith(there + ".")]
            assert not bad, f"{f.relative_to(ROOT)} imports {bad}"


def test_import_twin_stays_light() -> None:
    code = ("import sys, twin, twin.config, twin.types, twin.interfaces, twin.errors, "
            "twin.outputs; heavy = sorted({'mujoco', 'open3d', 'torch', 'ompl', 'pvlib', "
            "'rerun'} & set(sys.modules)); print(','.join(heavy))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=ROOT)
    assert out.stdout.strip() == "", f"import twin pulled in: {out.stdout.strip()}"
