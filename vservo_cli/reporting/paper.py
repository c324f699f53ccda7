"""The paper's suite as data: the rows of Tables 1-2 (each a scenario and its overrides), the
sensitivity sweep, and the paper's own values (paper_tables.yaml)."""


import yaml

from vservo_cli.core.builtin import builtin_dir

# Each row: (label as the paper writes it, scenario, overrides). Table 2's rows run without the head's
# control unless marked (PT), as the paper's do.
NO_PT = ["pantilt_control=false"]


TABLE1 = [
    ("actual", "paper-table1", []),
    ("actual (calibration -20%)", "paper-table1", ["camera_error=-0.2"]),
    ("actual (calibration +20%)", "paper-table1", ["camera_error=0.2"]),
    ("actual (calibration +40%)", "paper-table1", ["camera_error=0.4"]),
]


SIMPLE_ROWS = [  # the rows of Table 2's rotation and translation blocks
    ("actual", NO_PT),
    ("actual with measured q", [*NO_PT, "measured_q=true"]),
    ("actual (calibration +20%)", [*NO_PT, "camera_error=0.2"]),
    ("actual (calibration +40%)", [*NO_PT, "camera_error=0.4"]),
    ("actual (calibration -20%)", [*NO_PT, "camera_error=-0.2"]),
]


TABLE2 = {
    "paper-table2-rot": SIMPLE_ROWS,
    "paper-table2-trans": SIMPLE_ROWS,
    "paper-table2-full": [
        ("actual", NO_PT),
        ("actual with measured q", [*NO_PT, "measured_q=true"]),
        ("actual (calibration +20%)", [*NO_PT, "camera_error=0.2"]),
        ("actual (calibration -20%)", [*NO_PT, "camera_error=-0.2"]),
        ("actual (PT)", []),
        ("actual (calibration +20%) (PT)", ["camera_error=0.2"]),
        ("actual (calibration -20%) (PT)", ["camera_error=-0.2"]),
    ],
}


SENSITIVITY_TASKS = ("paper-table1", "paper-table2-rot", "paper-table2-trans", "paper-table2-full")


SENSITIVITY_ERRORS = (-0.3, -0.2, -0.1, 0.0, 0.1, 0.2, 0.3, 0.4)


CALIBRATION_ROWS = {"actual": 0.0, "actual (calibration +20%)": 0.2, "actual (calibration +40%)": 0.4,
                    "actual (calibration -20%)": -0.2}  # Table 2's rows by their calibration error  # fmt: skip


def paper_tables() -> dict:

    return yaml.safe_load((builtin_dir(".") / "paper_tables.yaml").read_text(encoding="utf-8"))


def parse_value(text: str):
    return yaml.safe_load(text)


def row_params(sets: list[str]) -> dict:
    """A row's settings (``key=value``, as --set writes them) as a run's overrides."""
    return {k: parse_value(v) for k, v in (x.split("=", 1) for x in sets)}
