"""Build-time page: the CLI reference, each command's own `--help` (mkdocs-gen-files runs this).

The commands are found the way a user finds them: `vservo --help` lists them, a group's `--help` lists
its subcommands, so a command added to the app shows here without editing this file.
"""

import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor

import mkdocs_gen_files

# `vservo ARGS`: the console script's entry point, named `vservo` in the usage lines it prints
RUN = "import sys; from vservo_cli.cli.main import main; sys.argv = ['vservo', *sys.argv[1:]]; main()"
ENV = {**os.environ, "COLUMNS": "100", "TERM": "dumb", "NO_COLOR": "1"}


def help_of(path: tuple[str, ...]) -> str:
    """The text `vservo PATH --help` prints (exit 0, or the build fails naming the command)."""
    r = subprocess.run([sys.executable, "-c", RUN, *path, "--help"], capture_output=True, text=True, env=ENV)
    if r.returncode != 0:
        raise RuntimeError(f"vservo {' '.join(path)} --help: exit {r.returncode}: {r.stderr.strip()}")
    return r.stdout.rstrip()


def subcommands(text: str) -> list[str]:
    """The names a help text lists under `Commands:`."""
    lines = text.splitlines()
    if "Commands:" not in lines:
        return []
    names = []
    for line in lines[lines.index("Commands:") + 1 :]:
        if not line.startswith("  "):
            break
        if not line.startswith("   "):  # a wrapped description is indented further
            names.append(line.split()[0])
    return names


def walk(path: tuple[str, ...], text: str) -> list[tuple[tuple[str, ...], str]]:
    """Every command under ``path`` with its help, depth first, in the order the app lists them."""
    names = subcommands(text)
    with ThreadPoolExecutor(max_workers=2) as pool:
        texts = list(pool.map(help_of, [(*path, n) for n in names]))
    found = [(path, text)]
    for name, sub in zip(names, texts, strict=True):
        found += walk((*path, name), sub)
    return found


def page(commands: list[tuple[tuple[str, ...], str]]) -> str:
    out = [
        "# CLI reference",
        "",
        "Generated when the site is built, from each command's own `--help` (`docs/gen_cli_reference.py`),",
        "so it is always the installed vservo's. Global options (`--quiet`, `--debug`, `--version`) go",
        "before the command. Exit codes: 0 done, 1 the work ran but failed, 2 bad usage or input,",
        "130 interrupted ([Architecture](../architecture.md#exit-codes-and-errors)).",
        "",
    ]
    for path, text in commands:
        out += [f"## `{' '.join(('vservo', *path))}`", "", "```text", text, "```", ""]
    return "\n".join(out)


with mkdocs_gen_files.open("reference/cli.md", "w") as f:
    f.write(page(walk((), help_of(()))))
mkdocs_gen_files.set_edit_path("reference/cli.md", "gen_cli_reference.py")
