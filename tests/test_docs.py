"""The README and docs/ hold together: length, links, the scene pages' outline.

Fast and without any simulation: it reads markdown files only.
"""
import re
from pathlib import Path
from urllib.parse import unquote

import pytest

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
DOCS = ROOT / "docs"
INDEX = DOCS / "index.md"

SCENE_HEADINGS = [
    "## What it models",
    "## How to run it",
    "## Verification and validation",
    "## Measured runs",
    "## What falls short",
]
# README sections whose tables must name where their numbers are kept
TABLE_SECTIONS = ("## Scenes", "## Verification", "## Performance")

LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")
FENCE = re.compile(r"^(```|~~~).*?^\1", re.M | re.S)
CODE_SPAN = re.compile(r"`[^`\n]*`")


def prose(text):
    """`text` without fenced code blocks and code spans (links there are not links)."""
    return CODE_SPAN.sub("", FENCE.sub("", text))


def relative_links(path):
    """(target, resolved path) of every relative link in the markdown file `path`."""
    out = []
    for target in LINK.findall(prose(path.read_text(encoding="utf-8"))):
        if re.match(r"^[a-zA-Z][a-zA-Z0-9+.-]*:", target) or target.startswith("#"):
            continue                      # a URL, mailto:, or an anchor in the same page
        file_part = unquote(target.split("#", 1)[0])
        out.append((target, (path.parent / file_part).resolve()))
    return out


def markdown_files():
    return [README, *sorted(DOCS.rglob("*.md"))]


def test_readme_is_short():
    n = len(README.read_text(encoding="utf-8").splitlines())
    assert n <= 250, f"README.md has {n} lines; at most 250 (move records to docs/)"


def test_quick_start_within_first_40_lines():
    lines = README.read_text(encoding="utf-8").splitlines()
    heads = [i for i, line in enumerate(lines[:40], 1) if line.strip() == "## Quick start"]
    assert heads, "the '## Quick start' heading must be within README.md's first 40 lines"


@pytest.mark.parametrize("path", markdown_files(), ids=lambda p: str(p.relative_to(ROOT)))
def test_relative_links_point_to_existing_files(path):
    broken = [t for t, target in relative_links(path) if not target.exists()]
    assert not broken, f"{path.relative_to(ROOT)}: broken links {broken}"


def test_every_doc_is_reachable_from_the_index():
    seen, todo = set(), [INDEX.resolve()]
    while todo:
        page = todo.pop()
        if page in seen:
            continue
        seen.add(page)
        for _, target in relative_links(page):
            if target.suffix == ".md" and target.is_file() and DOCS.resolve() in target.parents:
                todo.append(target)
    orphans = sorted(str(p.relative_to(ROOT)) for p in DOCS.rglob("*.md")
                     if p.resolve() not in seen)
    assert not orphans, f"not reachable from docs/index.md: {orphans}"


def test_readme_links_the_index():
    targets = {t for _, t in relative_links(README)}
    assert INDEX.resolve() in targets


def test_scene_pages_share_one_outline():
    pages = sorted((DOCS / "scenes").glob("*.md"))
    assert {p.stem for p in pages} >= {"turek_hron", "robotic_fish", "soft_eel", "pneunet"}
    for page in pages:
        heads = [line.rstrip() for line in prose(page.read_text(encoding="utf-8")).splitlines()
                 if line.startswith("## ")]
        assert heads == SCENE_HEADINGS, f"{page.relative_to(ROOT)}: headings {heads}"


def test_readme_result_tables_name_their_source():
    """A README table row with a number links the doc or data file holding it.

    The scene, verification and performance tables carry few numbers; every
    row of them with a digit outside code links a file under docs/ (where the
    measurement, or the published reference it is compared with, is recorded).
    """
    text = FENCE.sub("", README.read_text(encoding="utf-8")).splitlines()
    section, missing, counted = None, [], 0
    for i, line in enumerate(text):
        if line.startswith("## "):
            section = line.strip() if line.strip().startswith(TABLE_SECTIONS) else None
            continue
        if not (section and line.lstrip().startswith("|")):
            continue
        following = text[i + 1] if i + 1 < len(text) else ""
        if re.fullmatch(r"\s*\|(\s*:?-+:?\s*\|)+\s*", following):
            continue                      # a header row
        if re.fullmatch(r"\s*\|(\s*:?-+:?\s*\|)+\s*", line):
            continue                      # the separator
        counted += 1
        bare = LINK.sub("", CODE_SPAN.sub("", line))
        if not re.search(r"\d", bare):
            continue
        targets = [(README.parent / m.split("#")[0]).resolve()
                   for m in LINK.findall(CODE_SPAN.sub("", line))
                   if not re.match(r"^[a-zA-Z]+:", m)]
        sources = [t for t in targets if t.is_file() and DOCS.resolve() in t.parents]
        if not sources:
            missing.append(f"{section}: {line.strip()}")
    assert counted, "no tables found in the README's scene, verification and performance sections"
    assert not missing, ("rows with numbers but no link to the doc or JSON holding them:\n"
                         + "\n".join(missing))


def _validation_row(scene, key):
    import json

    report = json.loads((ROOT / "docs" / "figures" / f"validation_{scene}.json").read_text())
    return next(r for r in report["rows"] if r["key"] == key)


def test_readme_scene_numbers_are_the_validation_studys():
    """The scene table's distances from the papers are those docs/figures holds (written
    by ``python -m studies.validation``): a new run that moves them fails here until the
    README says so."""
    text = README.read_text()
    fish = re.search(r"tail at 1 Hz \+(\d+) % against the experiment, in 3D", text)
    assert fish, "the fish's row names its 1 Hz tail distance in 3D"
    assert int(fish[1]) == round(100 * _validation_row("robotic_fish",
                                                       "tail_1hz_sine_3d")["difference"])
    low = re.search(r"\+(\d+) % with its low-field ones", text)
    assert low, "the fish's row names the other reading of Table 1 too"
    assert int(low[1]) == round(100 * _validation_row(
        "robotic_fish", "tail_1hz_sine_3d_low_field")["difference"])
    eel = re.search(r"body wave ([\d.]+) body lengths \(its drive's own: ([\d.]+)\) "
                    r"against the experiment's ([\d.]+)", text)
    assert eel, "the eel's row names its body wave and its drive's"
    row = _validation_row("soft_eel", "wavelength_fluid_imposed")
    assert float(eel[1]) == round(row["value"], 2)
    assert float(eel[2]) == round(row["evidence"]["drive"], 2)
    assert float(eel[3]) == row["paper"]["experiment"]
    kin = re.search(r"a body bending exactly as driven, held free: ([\d.]+)\)", text)
    assert kin, "the eel's row names the kinematic wave of its drive"
    assert float(kin[1]) == round(row["evidence"]["kinematic_free"], 2)
    speed = re.search(r"swimming speed (\d+) mm/s against the experiment's (\d+) "
                      r"\(\+(\d+) %\)", text)
    assert speed, "the eel's row names its speed against the experiment's"
    row = _validation_row("soft_eel", "swim_speed_09hz")
    assert (int(speed[1]), int(speed[2]), int(speed[3])) == (
        round(row["value"]), round(row["paper"]["experiment"]), round(100 * row["difference"]))
    tip = re.search(r"tip under gravity (\d+) % off in x, (\d+) % in y", text)
    assert tip, "the actuator's row names its gravity tip distances"
    for got, key in zip(tip.groups(), ("tip_dx_gravity_3d", "tip_dy_gravity_3d"), strict=True):
        assert int(got) == round(100 * abs(_validation_row("pneunet", key)["difference"]))
    full = re.search(r"([\d.]+) % and ([\d.]+) % joined over the whole depth", text)
    assert full, "the actuator's row names the full-depth link's gravity tip distances"
    for got, key in zip(full.groups(), ("tip_dx_gravity_3d_link_full",
                                        "tip_dy_gravity_3d_link_full"), strict=True):
        assert float(got) == round(100 * abs(_validation_row("pneunet", key)["difference"]), 1)
