"""The report's comparison of the paper's dots with printed tags: each table task's calibrated row
run again with the tag cylinder (`paper-*-tags`) through the image pipeline, beside the dots' run."""

from vservo_cli.core.names import IMAGES
from vservo_cli.reporting.findings import CRITERION
from vservo_cli.reporting.paper import TABLE1, TABLE2
from vservo_cli.reporting.variants import HEADER, outcome_row

# each table task's "actual" row: its scenario, the sets of that row, and its tag variant
TAG_ROWS = [
    ("paper-table1", TABLE1[0][2], "paper-table1-tags"),
    *((task, rows[0][1], f"{task}-tags") for task, rows in TABLE2.items()),
]


def tag_runs() -> list[tuple[str, list[str], str]]:
    """The runs the section needs beyond the tables': each tag variant, through the image pipeline."""
    return [(tags, sets, IMAGES) for _, sets, tags in TAG_ROWS]


def tags_section(results: dict) -> list[str]:
    """The section's lines: per task, the dots' and the tags' run (`variants.outcome_row`). Single
    runs, one noise draw each: no ranking is stated."""
    lines = [
        "## Dots and tags",
        "",
        "Each table task's calibrated row again with `tag-cylinder` for the dots: the paper's cylinder as an "
        "octagonal prism with an AprilTag (36h11, 30 mm) on each face (`paper-*-tags`). Both go through the "
        "image pipeline — rendered frames, the dot tracker or the tag detector, the same pose (DeMenthon + "
        "Lowe's LM) and control. The error is the true one (the true arm and e_M_o), judged on the paper's "
        f"{CRITERION[0]:g} mm / {CRITERION[1]:g}°; a frame is counted when its tracker measured fewer features "
        "than were in view. One run each, one noise draw: a difference between two rows is not a ranking. The "
        "time a frame takes is measured in `benchmarks/bench_tags.py`, not here.",
        "",
        *HEADER,
    ]
    for task, sets, tags in TAG_ROWS:
        lines.append(outcome_row(task, "dots", results[(task, tuple(sets), IMAGES)]))
        lines.append(outcome_row(task, "tags", results[(tags, tuple(sets), IMAGES)]))
    return [*lines, ""]
