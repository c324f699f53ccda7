"""A table task run again under other conditions (tags for dots, a port under water), laid out row
by row beside its first run: the true error, the verdict on the paper's 5 mm / 1°, the frames in
which the tracker measured fewer features than were in view, and the features it measured more than
2 px from where they truly were (taken for another thing: a snow particle, a neighbour)."""

import math

from vservo_cli.reporting.findings import CRITERION

HEADER = [
    "| task | run | status | iterations | true error (mm, °) | within 5 mm / 1° | frames with a feature missed "
    "| features mistaken |",
    "|---|---|---|---|---|---|---|---|",
]


def outcome_row(task: str, label: str, outcome) -> str:
    """One run's row of `HEADER`'s table."""
    error = (outcome.error_mm, outcome.error_deg)
    known = all(math.isfinite(e) for e in error)
    within = "—" if not known else "yes" if error[0] <= CRITERION[0] and error[1] <= CRITERION[1] else "no"
    missed = "—" if outcome.missed_frames is None else str(outcome.missed_frames)
    mistaken = "—" if outcome.mistaken_features is None else str(outcome.mistaken_features)
    shown = f"{error[0]:.2f}, {error[1]:.3f}" if known else "—"
    return f"| {task} | {label} | {outcome.status} | {outcome.iterations} | {shown} | {within} | {missed} | {mistaken} |"
