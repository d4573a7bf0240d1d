"""The package keeps its layers: the import contract of ``pyproject.toml`` holds, an
import that climbs a layer breaks it, and no module imports itself round a cycle.

grimp (import-linter's graph) sees every import, those inside functions too, so an
import deferred into a function to dodge a cycle is caught like any other.
"""

import ast
import os
import shutil
import subprocess
import sys
from pathlib import Path

import grimp
import pytest

from skgranular._legacy import MOVED

ROOT = Path(__file__).resolve().parents[1]
LINT = shutil.which("lint-imports") or str(Path(sys.executable).parent / "lint-imports")


def lint(root: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(root)}
    return subprocess.run(
        [LINT, "--config", str(root / "pyproject.toml"), "--no-cache"],
        cwd=root,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )


def old_path_imports(root: Path) -> list[str]:
    """Imports of the flat layout's module paths (``skgranular.forecaster``, ...) inside the
    package.  They work at run time (``_legacy.py`` registers them) but name no module
    file, so grimp drops them and the contract cannot see where they climb to."""
    found = []
    for path in sorted((root / "skgranular").rglob("*.py")):
        if path.name == "_legacy.py":
            continue
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module] + [f"{node.module}.{alias.name}" for alias in node.names]
            else:
                continue
            for name in names:
                if any(name == old or name.startswith(old + ".") for old in MOVED):
                    found.append(f"{path.relative_to(root)}:{node.lineno} imports {name}")
                    break
    return found


def test_the_layers_contract_is_kept():
    done = lint(ROOT)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "0 broken" in done.stdout


@pytest.mark.parametrize(
    ("module", "planted"),
    [
        ("core/scaling.py", "from skgranular.cli import main"),  # the bottom imports the top
        ("solver/fluxes.py", "from skgranular.learning import MultiquadricRBFRegressor"),
        ("io/dem.py", "from skgranular.solver import simulate_collapse"),  # side by side
    ],
)
def test_an_import_that_climbs_a_layer_breaks_the_contract(tmp_path, module, planted):
    shutil.copytree(ROOT / "skgranular", tmp_path / "skgranular")
    shutil.copy(ROOT / "pyproject.toml", tmp_path / "pyproject.toml")
    target = tmp_path / "skgranular" / module
    # deferred into a function, as a cycle would be dodged: still an import
    target.write_text(target.read_text() + f"\n\ndef _planted():\n    {planted}\n")
    done = lint(tmp_path)
    assert done.returncode != 0
    assert "BROKEN" in done.stdout
    importer = "skgranular." + module.removesuffix(".py").replace("/", ".")
    assert importer in done.stdout


def test_no_module_imports_by_an_old_path():
    assert old_path_imports(ROOT) == []


@pytest.mark.parametrize(
    "planted",
    [
        "from skgranular.forecaster import CollapseForecaster",  # core imports forecasting
        "import skgranular.frameworks.eulerian",
        "from skgranular import physical",
    ],
)
def test_an_import_that_climbs_by_an_old_path_is_caught(tmp_path, planted):
    shutil.copytree(ROOT / "skgranular", tmp_path / "skgranular")
    shutil.copy(ROOT / "pyproject.toml", tmp_path / "pyproject.toml")
    target = tmp_path / "skgranular" / "core" / "scaling.py"
    target.write_text(target.read_text() + f"\n\ndef _planted():\n    {planted}\n")
    done = lint(tmp_path)
    assert done.returncode != 0 or old_path_imports(tmp_path), "the climb went unseen"
    assert any(line.startswith("skgranular/core/scaling.py") for line in old_path_imports(tmp_path))


def test_no_module_imports_itself_round_a_cycle():
    graph = grimp.build_graph("skgranular")
    # the root re-exports everything, and registers the old paths: it is above all else
    modules = sorted(set(graph.modules) - {"skgranular", "skgranular._legacy"})
    edges = {m: set(graph.find_modules_directly_imported_by(m)) & set(modules) for m in modules}
    # Kahn: peel off modules that import nothing left; a cycle is what never peels
    left = dict(edges)
    while True:
        free = [m for m, deps in left.items() if not deps & set(left)]
        if not free:
            break
        for m in free:
            del left[m]
    assert not left, f"modules in import cycles: {sorted(left)}"
