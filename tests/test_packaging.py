"""The wheel holds every package of the source tree: a subpackage left out of pyproject.toml would
install a vservo that cannot import itself."""

import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def test_every_package_of_the_tree_is_declared():
    declared = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    found = {
        ".".join(p.parent.relative_to(ROOT).parts) for p in (ROOT / "vservo_cli").rglob("__init__.py")
    }
    assert found | {"vservo_cli.datasets"} == declared


@pytest.mark.slow
def test_type_checkers_see_the_public_api(tmp_path):
    """The lazy exports are real names to mypy (TYPE_CHECKING imports): a wrong argument to
    `track_sequence` and a name the package lacks are caught; the docs' driver for a real arm
    (docs/python-api.md) passes ``mypy --strict`` as written (its `rig` is the user's), its names
    re-exported explicitly. mypy is given no path: it finds vservo_cli where the README's editable
    install (``editable_mode=strict``) or a wheel puts it, as a user's type checker does."""
    from mypy import api

    misuse = tmp_path / "misuse.py"
    misuse.write_text(
        "import vservo_cli as vs\n\n"
        "src = vs.open_source('frames/')\n"
        "tracks = list(vs.track_sequence(src, vs.load_target('mire2'), 42))\n"
        "error: type[Exception] = vs.VservoError\n"
        "vs.no_such_name\n"
    )
    cache = ["--cache-dir", str(tmp_path / "cache")]
    out, _, code = api.run([*cache, "--follow-imports=silent", str(misuse)])
    assert "Cannot find implementation or library stub" not in out, (
        f"mypy does not see vservo_cli: install it as the README says (editable_mode=strict)\n{out}")
    assert code == 1 and 'Argument 3 to "track_sequence" has incompatible type "int"' in out, out
    assert 'Module has no attribute "no_such_name"' in out and "VservoError" not in out, out
    page = (ROOT / "docs" / "python-api.md").read_text()
    driver = next(b for b in page.split("```python\n")[1:] if "rig.grab()" in b).split("```", 1)[0]
    script = tmp_path / "driver.py"
    script.write_text("from typing import Any\n\nrig: Any = None\nsend: Any = None\n" + driver)
    out, _, code = api.run([*cache, "--strict", "--follow-imports=silent", str(script)])
    assert code == 0, out
