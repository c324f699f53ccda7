"""The report as Markdown, and as one self-contained HTML page (the plots inlined)."""

import base64
import html
import re
from pathlib import Path

from vservo_cli.core.names import IMAGES
from vservo_cli.reporting.band import band_section
from vservo_cli.reporting.findings import disclosures
from vservo_cli.reporting.tables import AXES, status_of


def _fmt(values) -> str:
    return " | ".join("—" if values is None else f"{v:.1f}" for v in (values or [None] * 6))


def _table_md(rows) -> str:
    head = (
        "| | " + " | ".join(AXES) + " | paper: " + " | ".join(a.split("_")[0] for a in AXES)
        + " | status | true error mm, ° |\n"
    )  # fmt: skip
    head += "|---" * 15 + "|\n"
    body = ""
    for r in rows:
        paper = " | ".join("—" for _ in AXES) if r.paper is None else _fmt(r.paper)
        true = f"{r.true[0]:.1f}, {r.true[1]:.2f}" if r.true is not None else ""
        body += f"| {r.label} | {_fmt(r.ours)} | {paper} | {r.status} | {true} |\n"
    return head + body


def report_markdown(t1, t2, findings, runs, folder: Path, budget: list[str], pipeline: str, fitted: str) -> str:
    md = [
        "# vservo — the paper's experiments, reproduced",
        "",
        "Marchand, Chaumette, Spindler, Perrier, *Controlling an uninstrumented manipulator by visual servoing*, "
        "IJRR 21(7), 2002. Our rows come from the closed loop against the kinematic plant "
        + (
            "(`vservo replay --images`: rendered frames, the real tracker and pose)"
            if pipeline == IMAGES
            else "(`vservo replay`, feature level)"
        )
        + ", the achieved displacement measured by the plant's odometry; the paper's figures stand beside them. "
        "Translations in mm, rotations as θu in degrees. Regenerate with `vservo report`. "
        "The controller believes the pan/tilt head with errors (`errors.head` of `_paper-common.yaml`): one "
        "draw from the default head tolerances (numpy seed 2002), written down, not fitted to any row; it is "
        "why the (PT) rows differ from the fixed-head ones.",
        "",
        "## What the tables say",
        "",
        *[f"- {f}" for f in findings],
        "",
        "## How these numbers were obtained",
        "",
        *[f"- {line}" for line in disclosures(t1, t2, pipeline, fitted)],
        "",
        "## Table 1 — displacement specified as an image to reach (in R_Fm)",
        "",
        _table_md(t1),
        "## Table 2 — displacements in the initial object frame R_oi",
        "",
    ]
    for name, rows in t2.items():
        md += [f"### {name}", "", _table_md(rows)]
    md += [
        "## Sensitivity to the calibration error",
        "",
        "Feature level (projected dots). A run that did not converge is drawn as a red × and left out of "
        "the reading's figures.",
        "",
        "![sensitivity](plots/sensitivity.png)",
        "",
        *band_section(t1, t2),
        *budget,
        "## Runs (Fig. 6, and Fig. 7 for velocity control)",
        "",
    ]
    for name, _, o in runs:
        md.append(f"- **{name}**: {status_of(o)} after {o.iterations} iterations")
    md.append("")
    for name, kind, _ in runs:
        if (folder / "plots" / f"fig6-{name}.png").exists():
            md.append(f"![{name}](plots/fig6-{name}.png)")
            if kind == "velocity":
                md.append(f"![{name} trajectory](plots/fig7-{name}.png)")
    return "\n".join(md) + "\n"


def markdown_to_html(md: str, folder: Path, title: str = "vservo report") -> str:
    """The Markdown as a self-contained page (markdown-it-py, tables on; the plots inlined)."""
    from markdown_it import MarkdownIt

    body = MarkdownIt("commonmark").enable("table").render(md)

    def inline(m: re.Match) -> str:
        data = base64.b64encode((Path(folder) / html.unescape(m.group(1))).read_bytes()).decode()
        return f'src="data:image/png;base64,{data}"'

    body = re.sub(r'src="([^"]+\.png)"', inline, body)

    def page(m: re.Match) -> str:  # a page read in a browser links the pages beside it, not their Markdown
        html_page = m.group(1) + ".html"
        return f'href="{html_page}"' if (Path(folder) / html.unescape(html_page)).exists() else m.group(0)

    body = re.sub(r'href="([^":]+)\.md"', page, body)
    style = (
        "body{font-family:sans-serif;max-width:1100px;margin:2em auto;padding:0 1em}"
        "table{border-collapse:collapse;font-size:13px;margin:1em 0}td,th{border:1px solid #ccc;"
        "padding:3px 6px;text-align:right}td:first-child{text-align:left}img{max-width:100%}"
    )
    return (
        f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{html.escape(title)}</title>"
        f"<style>{style}</style></head><body>{body}</body></html>\n"
    )
