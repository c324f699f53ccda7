"""The report's answer to the paper's open question (section 3.4): the tasks of Tables 1 and 2 under
water, behind a flat and a dome port, the controller keeping the camera's in-air calibration."""

import math

from vservo_cli.core.names import IMAGES
from vservo_cli.experiment.scenario import load_scenario
from vservo_cli.reporting.findings import CRITERION
from vservo_cli.reporting.paper import TABLE1, TABLE2
from vservo_cli.reporting.variants import HEADER, outcome_row

# each task's calibrated row in air, and its runs behind each port (`underwater-*`)
PORTS = ("flat", "dome")
UNDERWATER_ROWS = [
    ("paper-table1", TABLE1[0][2], "underwater-table1"),
    ("paper-table2-trans", TABLE2["paper-table2-trans"][0][1], "underwater-table2-trans"),
]


def underwater_runs() -> list[tuple[str, list[str], str]]:
    """The runs the section needs beyond the tables': each task behind each port, through the images."""
    return [(f"{prefix}-{port}", sets, IMAGES) for _, sets, prefix in UNDERWATER_ROWS for port in PORTS]


def underwater_section(results: dict) -> list[str]:
    """The section's lines: the runs in air and behind each port, whether 5 mm / 1° holds on the
    true error, and the 300 mm move's bias against 300 / (1 + E) with the in-air belief's E behind the
    flat port (1/n − 1: the water's index scales the true focal length by n). One run each."""
    lines = [
        "## Under water",
        "",
        "The paper leaves it open (section 3.4): \"the method has not been tested in underwater condition\". "
        "Here the true camera looks through a port into sea water (n = 1.34) — a flat one (glass 10 mm thick, "
        "20 mm from the camera centre) or a 50 mm dome whose centre the camera centre misses by a few "
        "millimetres — while the controller keeps the camera's in-air calibration (`underwater-*`). Each ray is "
        "refracted exactly at both surfaces of the port (`core/housing.py`); the image is clear water's: "
        "attenuation, backscatter and marine snow are not modelled yet, nor a belief that knows the housing. "
        "Through the image pipeline; one run each.",
        "",
        *HEADER,
    ]
    verdicts = []
    for task, sets, prefix in UNDERWATER_ROWS:
        lines.append(outcome_row(task, "in air", results[(task, tuple(sets), IMAGES)]))
        for port in PORTS:
            outcome = results[(f"{prefix}-{port}", tuple(sets), IMAGES)]
            lines.append(outcome_row(task, f"{port} port", outcome))
            ok = outcome.error_mm <= CRITERION[0] and outcome.error_deg <= CRITERION[1]
            verdicts.append(f"`{task}` behind the {port} port: 5 mm / 1° {'holds' if ok else 'does not hold'} "
                            f"({outcome.error_mm:.1f} mm, {outcome.error_deg:.2f}°)")  # fmt: skip
    lines += ["", "- " + "; ".join(verdicts) + "."]
    flat = results[("underwater-table2-trans-flat", tuple(UNDERWATER_ROWS[1][1]), IMAGES)]
    n = load_scenario("underwater-table2-trans-flat").camera.housing.medium_index
    e = 1 / n - 1
    if flat.achieved is not None and math.isfinite(flat.achieved[0]):
        lines.append(
            f"- The 300 mm move behind the flat port comes out as {flat.achieved[0]:.1f} mm by the odometry; "
            f"the in-air belief is a calibration error E = 1/n − 1 = {100 * e:+.1f} %, and 300/(1+E) = "
            f"{300 / (1 + e):.1f} mm: the paper's Table 2 bias, with the water's index for the error."
        )
    return [*lines, ""]
