"""`vservo replay`: run a scenario in closed loop against the kinematic plant."""

from pathlib import Path

import typer

from vservo_cli.cli.common import (
    all_or_nothing,
    emit_json,
    info,
    refuse_folder_outputs,
    refuse_overwriting_inputs,
)
from vservo_cli.core.errors import FAILED, VservoError


def _list(value: bool) -> None:
    if value:
        from vservo_cli.experiment.scenario import builtin_scenarios

        for name, description, suites in builtin_scenarios():
            print(f"{name:28s} {description}" + (f"  [{', '.join(suites)}]" if suites else ""))
        raise typer.Exit()


@all_or_nothing
def replay(
    scenario: str = typer.Argument(
        ..., metavar="SCENARIO", help="Scenario file, or a built-in name (--list)."
    ),
    set_: list[str] = typer.Option([], "--set", help="Override a field: key.path=value (repeatable)."),
    images: bool = typer.Option(
        False, "--images", help="Render the camera's images and run the real tracker."
    ),
    out: Path = typer.Option(..., help="Folder for timeseries.csv, summary.json and the plots."),
    mcap: Path | None = typer.Option(
        None,
        help="Also an MCAP for Foxglove / rviz: /vservo/joint_states (the servo's estimate), "
        "/truth/joint_states (the plant's) and /vservo/pantilt, one message an iteration.",
    ),
    json_out: bool = typer.Option(False, "--json", help="Print summary.json on stdout."),
    list_: bool = typer.Option(
        False, "--list", callback=_list, is_eager=True, help="List the built-in scenarios."
    ),
) -> None:
    """Run SCENARIO in closed loop and write timeseries.csv, summary.json and the Fig. 6 (or Fig. 7) plots.

    summary.json holds the desired and achieved displacement (tx_mm … rz_deg, in the task's frame,
    achieved as the plant's odometry measures it), the true final error (true_error: error_mm,
    error_deg, from the true arm and e_M_o), converged, iterations and status. A run that
    does not converge (target lost, unreachable, diverged, joint limit, iteration limit) is exit 1.

    \b
    Example:
      vservo replay paper-table2-trans --set camera_error=0.2 --out runs/trans+20
    """
    from vservo_cli.experiment.loop import run
    from vservo_cli.experiment.scenario import load_scenario
    from vservo_cli.reporting.run import write_run

    refuse_folder_outputs(out)
    if mcap is not None:
        refuse_overwriting_inputs(mcap, scenario)  # the scenario file is not to become MCAP bytes
    sc = load_scenario(scenario, set_)
    result = run(sc, images=images)
    summary = write_run(result, sc, out, {"scenario": scenario, "set": set_, "images": images})
    if mcap is not None:
        _write_mcap(mcap, sc, result.series)
    if json_out:
        emit_json(summary)
    else:
        d, a = summary["desired"], summary["achieved"]
        info(f"{summary['scenario']}: {summary['status']} after {summary['iterations']} iterations")
        if d:
            info("desired  " + "  ".join(f"{k}={d[k]:8.1f}" for k in d))
        info("achieved " + "  ".join(f"{k}={a[k]:8.1f}" for k in a) + "   (as the odometry reads it)")
        e = summary["true_error"]
        if e["error_mm"] is not None:
            info(f"true error {e['error_mm']:.2f} mm, {e['error_deg']:.3f}° from the goal (the true arm and e_M_o)")
        info(f"wrote {out}")
    if not summary["converged"]:
        raise VservoError(f"{scenario}: the loop ended with status {summary['status']}", FAILED)


def _write_mcap(path: Path, sc, series) -> None:
    """The run's joints, believed and true, and the head's angles, at each iteration's time from the
    epoch `vservo synth` starts its recordings at."""
    from vservo_cli.experiment.scenario import truth
    from vservo_cli.experiment.synth import epoch_ns
    from vservo_cli.io.recording import write_mcap

    names = truth(sc).robot.joint_names

    def fill(w):
        for t, q, q_hat, pan, tilt in zip(
            series.t, series.q, series.q_hat, series.pan, series.tilt, strict=True
        ):
            ns = epoch_ns(t=t)
            if q_hat is not None:
                w.add_joint_state("/vservo/joint_states", ns, names, q_hat)
            w.add_joint_state("/truth/joint_states", ns, names, q)
            w.add_joint_state("/vservo/pantilt", ns, ["pan", "tilt"], [pan, tilt])

    write_mcap(path, fill)
