"""The pages of docs/ and the README read as a reference, not as a diary.

A commit hash or a date belongs on one kind of line only: the line under a
table of measured figures that says where they were measured,

    Measured at commit 2faf045 on 2026-12-18 (EPYC).

that is, a line that starts (after any indentation) with ``Measured at
commit <hash> on <YYYY-MM-DD> (<machine>)``; it may go on to name the
commits and dates of rows measured elsewhere. :func:`problems` reports, on
every other line of ``docs/*.md`` and ``README.md``:

- a commit hash: a word of 7 to 40 lower-case hexadecimal digits with at
  least one digit and at least one letter a-f. An md5 sum is one; an
  English word of the letters a-f ("effaced"), a number ("1312636") and the
  digits of a dotted DICOM UID ("1.2.840.10008.5.1.4.1.1.481.3") are not;
- an ISO date, ``YYYY-MM-DD``;
- a line that says "Measured at" (so capitalised) in any other form,
  outside an inline code span (so that prose can quote the form);

and on every line, those included, narration of how the project changed
or how it fares against an issue's targets: "not met", "is met", "are
met", "was met", "were met", "the issue's target", "issue target", "issue
<number>", "session", "previously", "used to be", "since then", "went
from", "than before", "not done yet".

Not reported, because reference prose needs them: "now" (a proof's "now
take"), "before" and "was" (the section before; the stack that was
meshed), "no longer" and "as before" (a part no longer overlaps; t as
before), "used to" (the depths used to place a point), "target" alone. A
condition that is satisfied "holds".
"""

import re

import pytest
from conftest import ROOT

PAGES = sorted((ROOT / "docs").glob("*.md")) + [ROOT / "README.md"]

HASH = re.compile(r"\b(?=[0-9a-f]*[0-9])(?=[0-9a-f]*[a-f])[0-9a-f]{7,40}\b")
DATE = re.compile(r"\b\d{4}-\d{2}-\d{2}\b")
MEASURED_AT = re.compile(r"^\s*Measured at commit [0-9a-f]{7,40} on \d{4}-\d{2}-\d{2} \([^()]+\)")
NARRATION = re.compile(
    r"\b(?:not met|is met|are met|was met|were met|the issue's target|issue target|issue \d+|sessions?|previously"
    r"|used to be|since then|went from|than before|not done yet)\b",
    re.IGNORECASE,
)


def problems(text):
    """The lines of a page that break the rules above, as ``(line number,
    what, the offending words)``."""
    found = []
    for number, line in enumerate(text.splitlines(), start=1):
        if "Measured at" in re.sub(r"`[^`]*`", "", line):
            if not MEASURED_AT.match(line):
                found.append((number, "a 'Measured at' line not of the form "
                              "'Measured at commit <hash> on <YYYY-MM-DD> (<machine>)'", line.strip()))
        else:
            found += [(number, "a commit hash", m.group()) for m in HASH.finditer(line)]
            found += [(number, "a date", m.group()) for m in DATE.finditer(line)]
        found += [(number, "narration", m.group()) for m in NARRATION.finditer(line)]
    return found


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_the_page_holds_no_history(page):
    assert problems(page.read_text(encoding="utf-8")) == []


PLANTED = [
    "the shell at 2389dea: 4.18 s",
    "(STL md5 b076e7bef3a9c0d1e2f3a4b5c6d7e8f9)",
    "Commit 08b298f4c1e2a3b4c5d6e7f8091a2b3c4d5e6f70, one run",
    "measured on 2026-12-17 with the default",
    "Target 10×: not met.",
    "every ROI at most 10 s: **met** in both; the target is met",
    "the conditions are met there",
    "(the issue's target is 10×)",
    "see the note on issue 9",
    "this session's runs",
    "as previously measured",
    "the average used to be slower",
    "since then the model reads short arrays",
    "the figure went from 0.0150 to 0.0112",
    "faster than before",
    "Not done yet: the rest of the pull",
    "measured at 4b67bdf, 2026-12-17",
    "Measured at commit 4b67bdf, 2026-12-17 (EPYC).",
    "Measured at commit 4b67bdf on 2026-12-17.",
    "Measured at commit 4b67bdf on 2026-12-17 (EPYC), which was met.",
    "the line `Measured at commit <hash>` follows; here commit 4b67bdf",
]


@pytest.mark.parametrize("line", PLANTED)
def test_a_planted_line_is_reported(line):
    page = f"# A page\n\nA reference line.\n{line}\nAnother reference line.\n"
    reported = problems(page)
    assert reported and {number for number, _, _ in reported} == {4}


REFERENCE = [
    "Measured at commit 2faf045 on 2026-12-18 (EPYC).",
    "  Measured at commit 7c028da on 2026-12-16 (Xeon); the branch and twoballs rows at commit 9a81110 on 2026-12-17.",
    "the surface is effaced, defaced; a decade",
    "BODY has 1312636 faces, 14 771 700 mm³ and 1,231,552 voxels",
    "SOPClassUID 1.2.840.10008.5.1.4.1.1.481.3",
    "within 1e-12, 2¹⁸ faces, colour #1f5fbf, 0x7fffffff",
    "Now take a pixel c; before the next section the set was empty",
    "where the parts no longer overlap, with t as before",
    "the depths used to place each point; the tolerance is 1.5 px",
    "Dyn and Farkhi (2000), Theorem 5.4",
    "each table is followed by `Measured at commit <hash> on <YYYY-MM-DD> (<machine>)`",
]


@pytest.mark.parametrize("line", REFERENCE)
def test_reference_prose_is_not_reported(line):
    assert problems(line) == []


def test_every_benchmark_script_has_its_section():
    page = (ROOT / "docs" / "benchmarks.md").read_text(encoding="utf-8")
    scripts = sorted(p.name for p in (ROOT / "benchmarks").glob("*.py") if not p.name.startswith("_"))
    assert scripts and [name for name in scripts if f"benchmarks/{name}" not in page] == []


def _anchor(heading):
    # GitHub's: lower case, punctuation but hyphens dropped, spaces to hyphens.
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def test_links_to_a_heading_find_it():
    headings = {page.name: {_anchor(m) for m in re.findall(r"^#+ (.+)$", page.read_text(encoding="utf-8"), re.M)}
                for page in PAGES}
    broken = []
    for page in PAGES:
        for target, anchor in re.findall(r"\]\((?:docs/)?([\w.-]+\.md)?#([\w-]+)\)", page.read_text(encoding="utf-8")):
            if anchor not in headings.get(target or page.name, ()):
                broken.append((page.name, f"{target}#{anchor}"))
    assert broken == []
