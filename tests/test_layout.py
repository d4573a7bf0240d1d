"""The public surface agrees with itself: ``__all__``, the API page and the CLI."""

import importlib
import re
from pathlib import Path

import pytest
from skgranular.frameworks import FRAMEWORKS

import skgranular
from skgranular.cli import _parser

ROOT = Path(__file__).resolve().parents[1]
API = ROOT / "docs" / "api.rst"
DOCUMENTED_MODULES = [
    "core.base",
    "core.defaults",
    "core.physical",
    "core.quantities",
    "core.scaling",
    "exceptions",
    "experiments",
    "forecasting.configurations",
    "forecasting.conformal",
    "forecasting.ensemble",
    "forecasting.ensemble_forecast",
    "forecasting.extrapolation",
    "forecasting.forecaster",
    "forecasting.calibration",
    "forecasting.recipe",
    "forecasting.similarity",
    "forecasting.guards",
    "forecasting.persistence",
    "forecasting.rollout",
    "forecasting.search",
    "io.dem",
    "io.dem_benchmark",
    "io.denoise",
    "io.profiles",
    "io.writing",
    "learning.frameworks",
    "metrics",
    "plotting",
    "solver.fluxes",
]


def api_entries() -> set[str]:
    text = API.read_text()
    return set(re.findall(r"^   ([A-Za-z_][\w.]*)$", text, flags=re.MULTILINE))


def constants_documented() -> str:
    return API.read_text().split("Constants\n---------", 1)[1]


def test_every_top_level_name_is_on_the_api_page_and_only_those():
    entries = api_entries()
    top = {e for e in entries if "." not in e}
    assert top == set(skgranular.__all__)


@pytest.mark.parametrize("module", DOCUMENTED_MODULES)
def test_module_all_and_the_api_page_agree(module):
    mod = importlib.import_module(f"skgranular.{module}")
    entries = api_entries()
    documented = {e[len(module) + 1 :] for e in entries if e.startswith(module + ".")}
    for name in mod.__all__:
        if name.isupper():  # constants are listed in the page's Constants section
            assert name in constants_documented(), name
        elif name not in skgranular.__all__:  # re-exported top-level names are listed once
            assert name in documented, f"{module}.{name} is public but not on the API page"
    assert documented <= set(mod.__all__), documented - set(mod.__all__)


def test_cli_framework_choices_are_the_registry():
    parser = _parser()
    fit = next(a for a in parser._subparsers._actions if a.dest == "command").choices["fit"]
    choices = next(a for a in fit._actions if a.dest == "framework").choices
    assert sorted(choices) == sorted(FRAMEWORKS)


def test_docs_math_renders_offline():
    """The docs serve their own MathJax (sphinx-mathjax-offline) instead of a CDN's, so the
    math of the user guide renders with no network connection."""
    conf = (ROOT / "docs" / "conf.py").read_text()
    assert '"sphinx-mathjax-offline"' in conf
    assert "mathjax_path" not in conf or "http" not in conf.split("mathjax_path", 1)[1][:200]
    assert "sphinx-mathjax-offline" in (ROOT / "pyproject.toml").read_text()


@pytest.mark.parametrize("layer", ["core", "io", "solver", "forecasting", "experiments"])
def test_the_user_guides_layout_names_every_module_of_a_layer(layer):
    guide = (ROOT / "docs" / "user_guide.rst").read_text()
    table = guide.split("Layout of the package", 1)[1].split("Where a new part goes", 1)[0]
    row = table.split(f"``{layer}/``", 1)[1].split("\n``", 1)[0]
    modules = sorted(p.name for p in (ROOT / "skgranular" / layer).glob("*.py"))
    assert [m for m in modules if m != "__init__.py" and f"``{m}``" not in row] == []
