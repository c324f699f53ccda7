"""The report's section on the figures of the image (Figs. 3-5) and the peg-in-hole (Fig. 8): the runs
computed (`scenes`), drawn (`figures`) and said in words."""

from pathlib import Path

from vservo_cli.core.names import IMAGES
from vservo_cli.experiment.scenario import load_scenario
from vservo_cli.reporting.figures import plot_fig3_4, plot_fig5, plot_insertion
from vservo_cli.reporting.scenes import FIG3_SCENARIO, fig3_run, fig5_desired, fig5_shifts, insertion_run


def figures_section(plots: Path, pipeline: str) -> list[str]:
    """Figs. 3-5 and the peg-in-hole into ``plots``; returns the report's sections. Figs. 3-4 are
    images of a run, so a feature-level report leaves them out, and runs the peg feature-level."""
    images = pipeline == IMAGES
    image, target, cases = fig5_desired(load_scenario(FIG3_SCENARIO))
    plot_fig5(image, target, cases, plots)
    shifts = fig5_shifts(target, cases)
    fig5 = (
        "Fig. 5: the desired position of a -500 mm move along the optical axis, planned from the pose that a "
        "camera believed with the calibration error computes (E scales px, py, u0 and v0): it lies "
        + ", ".join(f"{d:.0f} px" for e, d in shifts if e)
        + f" (for E = {', '.join(f'{100 * e:+.0f} %' for e, _ in shifts if e)}) from where the believed "
        "calibration puts it, on average over the dots."
    )
    if images:
        fig34 = fig3_run()
        plot_fig3_4(fig34, plots)
        text = (
            f"Fig. 3: {FIG3_SCENARIO} through the image pipeline ({fig34.status} after "
            f"{fig34.iterations} iterations): each rendered frame with the dots the tracker measured (green), "
            "the target frame from their pose, and the desired position the controller computes (eq. (10), red "
            "+, projected through the believed camera and target), linked to the dots. Fig. 4: the desired "
            "position in the first frame is where it would stay with the head fixed; with the head's control it "
            f"moved {fig34.moved_px:.0f} px in the image by the end. " + fig5
        )
        shown = ["![fig3](plots/fig3.png)", "", "![fig4](plots/fig4.png)", ""]
    else:
        text = "Figs. 3-4 show a run's rendered frames: left out of a feature-level report. " + fig5
        shown = []
    sc, r, peg = insertion_run(images=images)
    plot_insertion(sc, r, peg, plots, images)
    status = r.status
    how = "through the image pipeline" if images else "feature level"
    return [
        "## The image: Figs. 3-5",
        "",
        *shown,
        "![fig5](plots/fig5.png)",
        "",
        text,
        "",
        "## Peg-in-hole (section 3.3, Fig. 8)",
        "",
        "![insertion](plots/insertion.png)",
        "",
        "As the paper does it: `paper-peg-in-hole` reaches the learnt image of the peg (the end effector's "
        "cylinder, 5 cm radius) aligned over a second cylinder (4 cm), then slides over it under velocity "
        f"control along the target's z, {how}. The image was learnt with the peg held {peg.above_mm:g} mm above "
        "the post's top, the post's axis the true target's z there. Judged truly, by the paper's clearance "
        f"({peg.clearance_mm:g} mm), at every iteration, the approach included: whenever the peg's rim is below "
        "the post's top and it is not wholly beside the post, its axis offset plus the overlap times the sine "
        "of its tilt must stay within the clearance, or its wall cuts the post (a collision). "
        f"The run ended {status}; the peg went {peg.depth_mm:.1f} mm over the post (at least "
        f"{peg.required_mm:g} mm asked) using at most {peg.worst_mm:.1f} mm of the {peg.clearance_mm:g} mm"
        + (f"; its wall cut the post at iteration {peg.collided_at}" if peg.collided_at is not None else "")
        + f": **{peg.status}**.",
        "",
    ]
