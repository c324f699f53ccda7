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


WORDS = 100  # a paragraph of the report is cut, at its sentences, into paragraphs of about this many words
TOLERANCE_HEADING = "## Tolerance budget"
LAWS_HEADING = "## Which law?"


def findings_table(findings, budget: list[str]) -> list[str]:
    """The findings at a glance: a row each (`findings.Finding`), and where the tolerance study decides
    how rough the calibration may be, when the report has it (a heading of ``budget``)."""
    lines = [
        "| the paper's claim | ours | verdict | interval |",
        "|---|---|---|---|",
        *(f"| {f.claim} | {f.ours} | {f'**{f.verdict}**' if f.verdict else '—'} | {f.interval or '—'} |"
          for f in findings),
        "",
        "—: the reading gives the number and judges nothing; each finding is told in full under "
        "[What the tables say](#what-the-tables-say).",
    ]  # fmt: skip
    heading = next((h for h in budget if h.startswith(TOLERANCE_HEADING)), None)
    if heading:
        title = heading.lstrip("# ")
        lines.append(f"How rough the calibration may be for 5 mm / 1°: the tolerance study decides it in [{title}](#{slug(title)}).")
    if LAWS_HEADING in budget:
        title = LAWS_HEADING.lstrip("# ")
        lines.append(f"Which servo law misses least — the paper's PBVS, IBVS or 2½-D: [{title}](#{slug(title)}).")
    return [*lines, ""]


def slug(title: str) -> str:
    """A heading's anchor, as GitHub makes it (and `markdown_to_html`): lower case, punctuation
    dropped, spaces to hyphens."""
    return re.sub(r"[^\w\- ]", "", title.strip().lower()).replace(" ", "-")


def sentences(text: str) -> list[str]:
    """A paragraph's sentences: cut after a full stop followed by a capital, a code span or emphasis,
    not after an abbreviation ("Fig.", "eq.", "vs.")."""
    out, start = [], 0
    for m in re.finditer(r"(?<=[.!?])\s+(?=[A-Z`*\"])", text):
        word = text[:m.start()].rsplit(" ", 1)[-1]
        if word in ("Fig.", "Figs.", "eq.", "Eq.", "vs.", "cf.", "e.g.", "i.e.", "al."):
            continue
        out.append(text[start:m.start()])
        start = m.end()
    return [*out, text[start:]]


def paragraphs(md: str, words: int = WORDS) -> str:
    """The Markdown with each paragraph longer than ``words`` cut at its sentences into paragraphs of
    at most about that many (a sentence longer is left whole); tables, lists, headings and images as
    they are."""
    out = []
    for line in md.split("\n"):
        if len(line.split()) <= words or line.startswith(("|", "#", "!", "- ", "* ", " ")):
            out.append(line)
            continue
        chunks: list[list[str]] = [[]]
        for s in sentences(line):
            if chunks[-1] and len(" ".join([*chunks[-1], s]).split()) > words:
                chunks.append([])
            chunks[-1].append(s)
        out.append("\n\n".join(" ".join(c) for c in chunks))
    return "\n".join(out)


def report_markdown(
    t1, t2, findings, runs, folder: Path, budget: list[str], pipeline: str, fitted: tuple[list, dict]
) -> str:
    """The report: the findings' table first, then each finding in full, how the numbers were
    obtained, the tables, and each section led by its plot. ``fitted``: the declared fits and the rows
    each moves (`findings.disclosures`)."""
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
        "## The findings",
        "",
        *findings_table(findings, budget),
        "## What the tables say",
        "",
    ]
    for f in findings:
        md += [*(x for p in f.detail for x in (p, "")), *f.table, *([""] if f.table else [])]
    md += [
        "## How these numbers were obtained",
        "",
        *(x for block in disclosures(t1, t2, pipeline, fitted) for x in (block, "")),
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
        "![sensitivity](plots/sensitivity.png)",
        "",
        "Feature level (projected dots). A run that did not converge is drawn as a red × and left out of "
        "the reading's figures.",
        "",
        *band_section(t1, t2),
        *budget,
        "## Runs (Fig. 6, and Fig. 7 for velocity control)",
        "",
    ]
    shown = False
    for name, kind, _ in runs:
        if (folder / "plots" / f"fig6-{name}.png").exists():
            md.append(f"![{name}](plots/fig6-{name}.png)")
            if kind == "velocity":
                md.append(f"![{name} trajectory](plots/fig7-{name}.png)")
            shown = True
    md += [""] if shown else []
    for name, _, o in runs:
        md.append(f"- **{name}**: {status_of(o)} after {o.iterations} iterations")
    return paragraphs("\n".join(md) + "\n")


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

    def anchor(m: re.Match) -> str:  # the headings' anchors, as GitHub gives them to the Markdown
        return f'<h{m.group(1)} id="{slug(html.unescape(re.sub("<[^>]+>", "", m.group(2))))}">{m.group(2)}</h{m.group(1)}>'

    body = re.sub(r"<h([1-6])>(.*?)</h\1>", anchor, body)
    style = (
        "body{font-family:sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;line-height:1.45}"
        "table{border-collapse:collapse;font-size:13px;margin:1em 0}td,th{border:1px solid #ccc;"
        "padding:3px 6px;text-align:right}td:first-child{text-align:left}img{max-width:100%}"
        "th{cursor:pointer;background:#f3f3f3}th:hover{background:#e4e4e4}"
    )
    return (
        f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{html.escape(title)}</title>"
        f"<style>{style}</style></head><body>{body}<script>{SORT}</script></body></html>\n"
    )


# a click on a table's header sorts its rows by that column, numbers as numbers; again, the other way
SORT = (
    "document.querySelectorAll('th').forEach(th=>th.addEventListener('click',()=>{"
    "const b=th.closest('table').tBodies[0],i=[...th.parentNode.children].indexOf(th);"
    "const d=th.dataset.d=th.dataset.d==='1'?'-1':'1';"
    "const k=r=>{const s=(r.children[i]||{}).textContent||'',n=parseFloat(s.replace('\u2212','-'));"
    "return isNaN(n)?s.trim():n};"
    "[...b.rows].sort((x,y)=>{const a=k(x),c=k(y);"
    "return d*(typeof a===typeof c?(a<c?-1:a>c?1:0):typeof a==='number'?-1:1)}).forEach(r=>b.appendChild(r))}))"
)
