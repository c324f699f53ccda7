"""The values a sweep varies: --vary's lists and ranges read and checked against the scenario, and
the grid or the random draws of its runs."""

import itertools
import json
import math
import re

import numpy as np
import yaml

from vservo_cli.core.errors import VservoError
from vservo_cli.experiment.scenario import build, load_scenario
from vservo_cli.io.schema import load_yaml

NUMBER = re.compile(r"[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?")



INTEGER = re.compile(r"[-+]?\d+")



MAX_RUNS = 100_000  # a sweep larger than this is refused before anything runs (--max-runs)



def parse_values(text: str, key: str, max_runs: int = MAX_RUNS) -> list:
    """``v1,v2,...`` (numbers as numbers, anything else read as YAML) or an inclusive range
    ``start:stop:step`` of numbers.

    A ``:`` outside brackets or quotes is always a range: YAML would read ``0:0.4`` as a base-60
    number. A range of more than ``max_runs`` values is refused before it is built.
    """
    text = text.strip()
    if not text:
        raise VservoError(f"--vary {key}=: no value")
    items = _split(text, key)
    if len(items) == 1 and _unquoted_colon(text):
        return _range(text, key, max_runs)
    values = []
    for item in items:
        if _unquoted_colon(item):
            raise VservoError(
                f"--vary {key}={text}: {item.strip()!r} is neither a value nor a range start:stop:step"
            )
        if NUMBER.fullmatch(item.strip()):  # as a number, not YAML's (which reads 1e-05 as a text)
            values.append(int(item) if INTEGER.fullmatch(item.strip()) else float(item))
            continue
        try:
            values.append(load_yaml(item))  # bounded as --set's values are: no alias bomb, no depth
        except yaml.YAMLError as e:
            raise VservoError(f"--vary {key}={text[:80]}: {item.strip()[:40]!r} is not a value ({e})") from None
    return values



def _unquoted_colon(item: str) -> bool:
    return ":" in item and not item.strip().startswith(("[", "{", '"', "'"))



def _range(text: str, key: str, max_runs: int) -> list[float]:
    parts = text.split(":")
    try:
        start, stop, step = (float(x) for x in parts) if len(parts) == 3 else (None,) * 3
    except ValueError:
        start = None
    if start is None:
        raise VservoError(f"--vary {key}={text}: a range is start:stop:step, three numbers")
    if not all(map(math.isfinite, (start, stop, step))):
        raise VservoError(f"--vary {key}={text}: a range's bounds and step must be finite numbers")
    if step == 0 or (stop - start) / step < -1e-9:
        raise VservoError(f"--vary {key}={text}: the range is empty")
    span = (stop - start) / step
    if not span < max_runs:  # also an infinite span, as from 0:1e308:1e-308
        raise VservoError(f"--vary {key}={text}: {span:.3g} values, more than --max-runs {max_runs}")
    n = math.floor(span + 1e-9) + 1
    if n > max_runs:
        raise VservoError(f"--vary {key}={text}: {n:.3g} values, more than --max-runs {max_runs}")
    return [round(start + i * step, 12) for i in range(n)]



def _split(text: str, key: str) -> list[str]:
    """Split on commas outside brackets, so that [0,0,1] stays one value."""
    out, depth, cur = [], 0, ""
    for ch in text:
        depth += ch in "[{"
        depth -= ch in "]}"
        if ch == "," and depth == 0:
            out.append(cur)
            cur = ""
        else:
            cur += ch
    out.append(cur)
    if any(not v.strip() for v in out):
        raise VservoError(f"--vary {key}={text}: an empty item")
    return out



def parse_vary(items: list[str], max_runs: int = MAX_RUNS) -> dict[str, list]:
    grid = {}
    for item in items:
        key, sep, values = item.partition("=")
        if not sep or not key.strip():
            raise VservoError(f"--vary {item!r}: expected key=v1,v2,... or key=start:stop:step")
        if key.strip() in grid:
            raise VservoError(f"--vary {key.strip()}: given twice")
        values = parse_values(values, key.strip(), max_runs)
        grid[key.strip()] = list({json.dumps(v, sort_keys=True): v for v in values}.values())  # 0.1 = 1e-1: once
    return grid



def count_runs(grid: dict[str, list]) -> int:
    return math.prod(len(v) for v in grid.values())



def grid_runs(grid: dict[str, list]) -> list[dict]:
    """Every combination of the varied values (a product), in a stable order."""
    keys = list(grid)
    return [dict(zip(keys, combo, strict=True)) for combo in itertools.product(*(grid[k] for k in keys))]



def sample_runs(grid: dict[str, list], samples: int, seed: int) -> list[dict]:
    """Monte Carlo: each key drawn uniformly between the smallest and largest of its values, and the
    scenario's seed drawn too, so that every run also has its own noise."""
    rng = np.random.default_rng(seed)
    runs = []
    for _ in range(samples):
        run = {}
        for k, values in grid.items():
            nums = [v for v in values if _is_number(v)]
            if len(nums) != len(values):
                run[k] = values[int(rng.integers(len(values)))]
            else:
                run[k] = round(float(rng.uniform(min(nums), max(nums))), 9)
        run.setdefault("seed", int(rng.integers(1 << 31)))
        runs.append(run)
    return runs



def check_values(scenario: str, grid: dict[str, list]) -> None:
    """Every varied value must make a valid scenario: checked before any run starts, one key at a
    time (each distinct value, or only the smallest and largest of more than 1000 numbers: the
    schema's bounds are intervals). The first that does not is a VservoError naming it."""
    for key, values in grid.items():
        distinct = list({json.dumps(v, sort_keys=True): v for v in values}.values())
        if len(distinct) > 1000 and all(_is_number(v) for v in distinct):
            distinct = [min(distinct), max(distinct)]
        for v in distinct:
            try:
                build(load_scenario(scenario, [f"{key}={json.dumps(v)}"]))  # as a run would: q0 against the arm
            except VservoError as e:
                raise VservoError(f"--vary {key}={json.dumps(v)}: {e}") from None



def _is_number(v) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)
