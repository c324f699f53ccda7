"""report.html read as a browser shows it: every plot it names is a file, every table has a header
row, no paragraph or list item is a wall of more than 120 words, every link within the page lands on
a heading. The checker is tested on small pages first, then run on the whole report."""

import re
from html.parser import HTMLParser
from pathlib import Path

import pytest

from vservo_cli.reporting.markdown import markdown_to_html, paragraphs

WORDS = 120  # the most words a paragraph or a list item of the report may hold
PNG = b"\x89PNG\r\n\x1a\n"  # enough of a PNG for the page to inline it


class _Page(HTMLParser):
    """The page's paragraphs and list items (tag, words, first words), its tables (whether each has
    a <thead> with <th> cells), its images' sources, its in-page links and its elements' ids."""

    def __init__(self):
        super().__init__()
        self.blocks, self.tables, self.images, self.links, self.ids = [], [], [], [], set()
        self._open = []  # the paragraphs and list items open at this point: [tag, text]

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if "id" in attrs:
            self.ids.add(attrs["id"])
        if tag in ("p", "li"):
            self._open.append([tag, []])
        elif tag == "table":
            self.tables.append({"thead": False, "th": 0})
        elif tag == "thead" and self.tables:
            self.tables[-1]["thead"] = True
        elif tag == "th" and self.tables and self.tables[-1]["thead"]:
            self.tables[-1]["th"] += 1
        elif tag == "img":
            self.images.append(attrs.get("src", ""))
        elif tag == "a" and attrs.get("href", "").startswith("#"):
            self.links.append(attrs["href"][1:])

    def handle_endtag(self, tag):
        if tag in ("p", "li") and self._open and self._open[-1][0] == tag:
            _, text = self._open.pop()
            words = " ".join(text).split()
            self.blocks.append((tag, len(words), " ".join(words[:12])))

    def handle_data(self, data):
        for block in self._open:  # a list item holds the words of the paragraphs inside it too
            block[1].append(data)


def problems(md: str, page: str, folder: Path) -> list[str]:
    """What keeps the page from being read in minutes: a plot of the Markdown (`![..](path)`) that is
    not a file in ``folder``, an image not inlined, a table without a header row, a paragraph or list
    item of more than WORDS words, a link within the page to no element."""
    parsed = _Page()
    parsed.feed(page)
    out = [f"no file {p}" for p in re.findall(r"!\[[^\]]*\]\(([^)\s]+)\)", md) if not (folder / p).is_file()]
    out += [f"an image not inlined: {src[:40]}" for src in parsed.images if not src.startswith("data:image/png;base64,")]
    out += [f"table {i} has no <thead> with <th> cells" for i, t in enumerate(parsed.tables) if not t["th"]]
    out += [f"<{tag}> of {n} words: {start} …" for tag, n, start in parsed.blocks if n > WORDS]
    out += [f"a link to #{a}, no such element" for a in parsed.links if a not in parsed.ids]
    return out


def _sample(tmp_path: Path, md: str) -> list[str]:
    (tmp_path / "plots").mkdir(exist_ok=True)
    (tmp_path / "plots" / "a.png").write_bytes(PNG)
    return problems(md, markdown_to_html(md, tmp_path), tmp_path)


def _words(n: int) -> str:
    return " ".join(f"w{i}" for i in range(n - 1)) + " end."


def test_the_checker_passes_a_page_made_to_be_read(tmp_path):
    """Headings, a plot that is a file, a table with its header, a list and paragraphs of 120 words."""
    md = (
        "# A report\n\n[the findings](#the-findings)\n\n## The findings\n\n![a](plots/a.png)\n\n"
        f"| claim | ours |\n|---|---|\n| x | 1.0 |\n\n- {_words(120)}\n\n{_words(120)}\n"
    )
    assert _sample(tmp_path, md) == []


def test_the_checker_fails_a_paragraph_of_121_words(tmp_path):
    (found,) = _sample(tmp_path, f"# A report\n\n{_words(121)}\n")
    assert found.startswith("<p> of 121 words")


def test_the_checker_fails_a_list_item_of_121_words_and_counts_its_paragraphs(tmp_path):
    """A list item's words are those of all its paragraphs: two of 61 make one of 122."""
    (found,) = _sample(tmp_path, f"- {_words(121)}\n")
    assert found.startswith("<li> of 121 words")
    (found,) = _sample(tmp_path, f"- {_words(61)}\n\n  {_words(61)}\n")
    assert found.startswith("<li> of 122 words")


def test_the_checker_fails_a_missing_plot_a_headless_table_and_a_dangling_link(tmp_path):
    md = "![b](plots/b.png)\n\n[there](#nowhere)\n"
    page = "<table><tr><td>1</td></tr></table><p><a href='#nowhere'>there</a></p>"
    assert problems(md, page, tmp_path) == [
        "no file plots/b.png",
        "table 0 has no <thead> with <th> cells",
        "a link to #nowhere, no such element",
    ]


def test_a_long_paragraph_is_cut_at_its_sentences_and_keeps_every_word(tmp_path):
    """`paragraphs` cuts a paragraph of 300 words at its sentences (not after "Fig." or "vs.") into
    paragraphs the checker passes; their words, in order, are the paragraph's."""
    sentence = "The arm ends 2.4 mm vs 2.5 mm from its goal, as Fig. 6 shows with " + _words(30)
    text = " ".join([sentence] * 7)
    cut = paragraphs(f"# A report\n\n{text}\n")
    assert cut.split() == f"# A report {text}".split() and cut.count("\n\n") > 2
    assert "Fig.\n" not in cut and "vs.\n" not in cut
    assert _sample(tmp_path, cut) == []


@pytest.mark.slow
def test_the_report_reads_in_minutes(whole_report):
    """The whole report.html: every plot of report.md a file, inlined; every table with a header row;
    no paragraph or list item over 120 words; every link within the page lands on a heading."""
    md = (whole_report / "report.md").read_text()
    page = (whole_report / "report.html").read_text()
    assert problems(md, page, whole_report) == []


@pytest.mark.slow
def test_the_report_opens_with_its_findings_table(whole_report):
    """After the title and the introduction, the findings as a table, a row each, with its verdict,
    and a pointer to the tolerance study's decision where the report has it; each section with a plot
    is led by it."""
    md = (whole_report / "report.md").read_text()
    head = md.split("## The findings\n\n", 1)[1].split("\n## ", 1)[0]
    assert md.index("## The findings") < md.index("## What the tables say") < md.index("## Table 1")
    assert head.startswith("| the paper's claim | ours | verdict | interval |\n|---|---|---|---|\n")
    rows = [line for line in head.splitlines() if line.startswith("| ") and "---" not in line][1:]
    assert len(rows) == 8 and "| Image to reach (Table 1)" in rows[0]
    held = r"(holds|does not hold( in \d+ of \d+ runs)?)"
    verdict = re.compile(rf"—|\*\*{held}( on the true error; {held} by the odometry)?\*\*")
    assert all(verdict.fullmatch(r.strip("|").split(" | ")[2].strip()) for r in rows), rows
    if "## Tolerance budget" in md:
        assert "(#tolerance-budget-how-rough-may-the-calibration-be)" in head
    for section in re.split(r"\n(?=#{2,3} )", md)[1:]:
        lines = [line for line in section.splitlines()[1:] if line.strip()]
        if any(line.startswith("![") for line in lines):
            assert lines[0].startswith("!["), section.splitlines()[0]
