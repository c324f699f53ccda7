"""Reading a scenario: a built-in name or a file, ``extends: NAME`` (another scenario, built-in or a
path, overridden key by key), then ``--set key.path=value`` overrides (the value read as YAML: 0.2,
true, [1, 2]), validated; and the built-in suites."""

import functools
from pathlib import Path

import yaml

from vservo_cli.core.builtin import builtin_dir, resolve
from vservo_cli.core.errors import VservoError
from vservo_cli.core.files import read_text
from vservo_cli.experiment.scenario.schema import TASK_KINDS, Scenario
from vservo_cli.io.schema import load_yaml, validate_model


def _merge(base: dict, over: dict) -> dict:
    out = dict(base)
    for k, v in over.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


@functools.lru_cache(maxsize=64)
def _parsed(path: str, mtime_ns: int, size: int):
    """A scenario file's YAML, parsed once per version of it (every run of a sweep reads its
    scenario and the bases it extends)."""
    return load_yaml(read_text(Path(path), "scenario"))


MAX_EXTENDS = 32  # scenarios a chain of 'extends' may hold: the paper's go 2 deep


def _read(name_or_path: str | Path, seen: tuple = ()) -> dict:
    path = resolve(name_or_path, "scenarios", ".yaml")
    if path in seen:
        raise VservoError(f"{path}: 'extends' goes round in a circle")
    if len(seen) >= MAX_EXTENDS:
        raise VservoError(f"{seen[0]}: 'extends' goes more than {MAX_EXTENDS} files deep")
    try:
        st = path.stat()
        doc = _copied(_parsed(str(path), st.st_mtime_ns, st.st_size))  # apply_set changes it
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as e:
        raise VservoError(f"{path}: cannot read scenario ({str(e).splitlines()[0]})") from None
    if not isinstance(doc, dict):
        raise VservoError(f"{path}: a scenario is a mapping of keys")
    base = doc.pop("extends", None)
    return _merge(_read(base, (*seen, path)), doc) if base else doc


def apply_set(doc: dict, assignment: str) -> dict:
    """``key.path=value`` set into the scenario's mapping (the value read as YAML); a number in the
    path indexes a list, so ``rig_error.pt_M_m.t.0=0.02`` moves one coordinate."""
    key, sep, text = assignment.partition("=")
    if not sep or not key:
        raise VservoError(f"--set {assignment!r}: expected key.path=value")
    try:
        value = load_yaml(text)
    except yaml.YAMLError:
        raise VservoError(f"--set {assignment!r}: the value is not valid YAML") from None
    return assign(doc, key, value)


def assign(doc: dict, key: str, value: object) -> dict:
    """``value`` set at ``key.path`` of the scenario's mapping, as `apply_set` does with a value read."""
    parts = key.strip().split(".")
    node = doc
    for i, p in enumerate(parts):
        last = i == len(parts) - 1
        if isinstance(node, list):
            if not p.isdigit() or int(p) >= len(node):
                raise VservoError(f"--set {key}: {p} is not an index of a list of {len(node)}")
            if last:
                node[int(p)] = value
            else:
                node = node[int(p)]
        elif isinstance(node, dict):
            if last:
                node[p] = value
            else:
                node = node.setdefault(p, {})
        else:
            raise VservoError(f"--set {key}: {'.'.join(parts[:i])} holds a value, not keys")
    return doc


def load_scenario(name_or_path: str | Path, overrides: list[str] = (), params: dict | None = None) -> Scenario:
    """A built-in scenario or a file, with ``--set`` overrides, then ``params`` (key.path → a value
    already parsed: a sweep's run, whose values need no YAML reading), validated."""
    doc = _read(name_or_path)
    for assignment in overrides:
        doc = apply_set(doc, assignment)
    for key, value in (params or {}).items():
        doc = assign(doc, key, _copied(value))
    return validate(doc, str(name_or_path))


def _copied(value):
    """A copy of YAML's or JSON's data (mappings, lists and immutable scalars), each container anew: a
    sixth of `copy.deepcopy`'s time, which a sweep's every run pays."""
    if isinstance(value, dict):
        return {k: _copied(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_copied(v) for v in value]
    if isinstance(value, tuple):
        return tuple(_copied(v) for v in value)
    return value


def validate(doc: dict, where: str) -> Scenario:
    return validate_model(Scenario, doc, where, TASK_KINDS)


def builtin_scenarios() -> list[tuple[str, str, list[str]]]:
    """(name, description, suites) of every built-in scenario (files starting with _ are bases)."""
    out = []
    for path in sorted(builtin_dir("scenarios").glob("*.yaml")):
        if path.name.startswith("_"):
            continue
        sc = load_scenario(path)
        out.append((path.stem, sc.description, sc.suite))
    return out


def suite(name: str) -> list[str]:
    names = [n for n, _, suites in builtin_scenarios() if name in suites]
    if not names:
        raise VservoError(f"no built-in suite {name!r}")
    return names


# ---------------------------------------------------------------------------------------------
