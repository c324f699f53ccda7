"""The tour runs as written: every shell command of the documentation's pages, in page order, each
with the exit code its page gives it, so that the pages and the code cannot drift apart.

A page's tour is its fenced ```bash and ```console blocks (a console block's commands are its `$ `
lines). A block runs with exit 0 unless the HTML comment on the line before it says otherwise:

    <!-- tour: exit 2 -->               every command of the block exits 2
    <!-- tour: skip, runs 4 min -->     the block is left out (the page says why, and for how long)

```sh blocks are set-up commands (pip, apt-get) that a test cannot run; they hold nothing else.
Each page runs on its own, from a scratch folder holding a copy of the clone's `calib/` (the pages
run from the clone's root); `NAME=value` lines stay set for the page's later commands.
"""

import os
import re
import shutil
import stat
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from tests.helpers import HANG_GUARD_S

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
VISP_IMAGES = Path("/usr/share/visp-images-data/ViSP-images")

FENCE = re.compile(r"^```(\w*)\s*$")
MARKER = re.compile(r"^<!--\s*tour:\s*(.*?)\s*-->$")
ASSIGNMENT = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*=\S*$")  # once quotes and $(...) are taken out
SET_UP = ("pip ", "apt-get ", "sudo ", "python -m pip ", "git clone ")


def nav_pages() -> list[str]:
    """The pages of mkdocs.yml's nav that are files of docs/ (not generated), in the nav's order."""
    found = []

    def walk(node) -> None:
        if isinstance(node, str):
            found.append(node)
        elif isinstance(node, list):
            for x in node:
                walk(x)
        elif isinstance(node, dict):
            for x in node.values():
                walk(x)

    walk(yaml.safe_load((ROOT / "mkdocs.yml").read_text())["nav"])
    return [p for p in found if (DOCS / p).is_file()]


def blocks(text: str) -> list[tuple[str, str, str | None]]:
    """Each fenced block of a markdown text: (language, body, the tour marker on the line before it)."""
    lines = text.splitlines()
    out, k = [], 0
    while k < len(lines):
        opened = FENCE.match(lines[k].strip())
        if not opened or not lines[k].startswith("```"):  # an indented fence is inside a list: not ours
            k += 1
            continue
        before = lines[k - 1].strip() if k else ""
        marker = MARKER.match(before)
        end = next(j for j in range(k + 1, len(lines)) if lines[j].strip() == "```")
        out.append((opened.group(1), "\n".join(lines[k + 1 : end]), marker.group(1) if marker else None))
        k = end + 1
    return out


def commands(language: str, body: str) -> list[str]:
    """The shell commands of a block, a line continued by a backslash joined to the next."""
    if language == "console":
        lines, current = [], None
        for line in body.splitlines():
            if line.startswith("$ "):
                current = line[2:]
                lines.append(current)
            elif lines and lines[-1].endswith("\\"):
                lines[-1] += "\n" + line
        body = "\n".join(lines)
    joined = re.sub(r"\\\n\s*", "", body)
    return [c.strip() for c in joined.splitlines() if c.strip() and not c.strip().startswith("#")]


def expected_code(marker: str | None) -> int | None:
    """The exit code a marker asks for; None for a block left out."""
    if marker is None:
        return 0
    if marker.startswith("skip,") and marker[5:].strip():
        return None
    found = re.fullmatch(r"exit (\d+)", marker)
    assert found, f"tour marker {marker!r}: write 'exit N' or 'skip, WHY'"
    return int(found.group(1))


def tour(page: str) -> list[tuple[str, int]]:
    """A page's commands to run, in order, with their exit codes (assignments kept as commands)."""
    out = []
    for language, body, marker in blocks((DOCS / page).read_text()):
        if language not in ("bash", "console"):
            continue
        code = expected_code(marker)
        if code is not None:
            out += [(c, code) for c in commands(language, body)]
    return out


def is_assignment(command: str) -> bool:
    """`NAME=value` alone (a variable for the page's later commands), not `NAME=value command`."""
    bare = re.sub(r"\$\([^()]*\)", "x", re.sub(r"\"[^\"]*\"|'[^']*'", "x", command))
    return bool(ASSIGNMENT.match(bare))


def shims(folder: Path) -> Path:
    """A bin/ whose `vservo` and `python` are this interpreter's, as a user's PATH has them."""
    bin_ = folder / ".tour-bin"
    bin_.mkdir()
    for name, line in [
        ("vservo", f'exec "{sys.executable}" -m vservo_cli "$@"'),
        ("python", f'exec "{sys.executable}" "$@"'),
    ]:
        path = bin_ / name
        path.write_text(f"#!/bin/sh\n{line}\n")
        path.chmod(path.stat().st_mode | stat.S_IXUSR | stat.S_IXGRP | stat.S_IXOTH)
    return bin_


PAGES = nav_pages()


def test_every_marker_is_understood_and_set_up_blocks_hold_set_up_only():
    """A misspelt marker would silently run or skip a block; a command in a ```sh block would escape
    the tour. Neither passes; the README's set-up block is held to the same rule."""
    for page in [*PAGES, "../README.md"]:
        for language, body, marker in blocks((DOCS / page).read_text()):
            if marker is not None:
                expected_code(marker)
            if language == "sh":
                for c in commands("bash", body):
                    assert c.startswith(SET_UP), (
                        f"{page}: a ```sh block runs {c!r}: make it ```bash, in the tour"
                    )


def test_the_readme_commands_are_the_quickstarts():
    """The README's quickstart is the quickstart page's, command for command and in order: the
    quickstart's run in the tour is the README's (a block marked skip, such as the cluster's, aside)."""
    readme = [c for language, body, marker in blocks((ROOT / "README.md").read_text())
              if language == "bash" and expected_code(marker) is not None for c in commands(language, body)]  # fmt: skip
    quickstart = [c for c, _ in tour("quickstart.md")]
    assert readme, "the README has no quickstart commands"
    rest = iter(quickstart)
    assert all(c in rest for c in readme), "README's bash commands are not the quickstart page's, in order"


@pytest.mark.slow
@pytest.mark.parametrize("page", [p for p in PAGES if tour(p)])
def test_the_page_runs_as_written(page, tmp_path):
    """Every command of the page, in order, from a scratch folder, exits as the page says."""
    steps = tour(page)
    if any(str(VISP_IMAGES) in c for c, _ in steps) and not (VISP_IMAGES / "calibration").is_dir():
        pytest.skip("ViSP image set absent: apt-get install -y visp-images-data")
    shutil.copytree(ROOT / "calib", tmp_path / "calib")
    env = {**os.environ, "PATH": f"{shims(tmp_path)}{os.pathsep}{os.environ['PATH']}"}
    assignments: list[str] = []
    for command, code in steps:
        if is_assignment(command):
            assignments.append(command)
            continue
        script = "\n".join([*assignments, command])
        r = subprocess.run(
            ["bash", "-c", script],
            cwd=tmp_path,
            env=env,
            capture_output=True,
            text=True,
            timeout=HANG_GUARD_S,
        )
        tail = "\n".join(r.stderr.strip().splitlines()[-5:])
        assert r.returncode == code, (
            f"{page}: `{command}` exited {r.returncode}, the page says {code}:\n{tail}"
        )
