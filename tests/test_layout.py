"""The public surface agrees with itself: ``__all__``, the API page and the CLI."""

import importlib
import re
from pathlib import Path

import pytest

import skgranular
from skgranular.cli import _parser
from skgranular.frameworks import FRAMEWORKS

API = Path(__file__).resolve().parents[1] / "docs" / "api.rst"
DOCUMENTED_MODULES = [
    "configurations",
    "defaults",
    "experiments",
    "forecaster",
    "frameworks",
    "guards",
    "io",
    "metrics",
    "plotting",
    "quantities",
    "rollout",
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
    documented = {e.split(".", 1)[1] for e in entries if e.startswith(module + ".")}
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
