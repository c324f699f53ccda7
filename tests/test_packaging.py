"""The wheel holds every package of the source tree: a subpackage left out of pyproject.toml would
install a vservo that cannot import itself."""

import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def test_every_package_of_the_tree_is_declared():
    declared = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    found = {
        ".".join(p.parent.relative_to(ROOT).parts) for p in (ROOT / "vservo_cli").rglob("__init__.py")
    }
    assert found | {"vservo_cli.datasets"} == declared
