"""The interface tables of docs/fmus.md are what the FMUs declare, and the
README and docs speak to their readers."""

import re
from pathlib import Path

import pytest
from fmpy import read_model_description

from cosim.commands.describe import markdown

FMUS_DOC = (Path(__file__).resolve().parents[1] / "docs" / "fmus.md").read_text()


def test_interface_tables_match_the_fmus(fmu_paths):
    for name in ("ShiftActuatorPlant", "FiniteTimeAdaptiveController"):
        table = markdown(read_model_description(str(fmu_paths[name]), validate=False))
        assert table in FMUS_DOC, (f"docs/fmus.md table of {name} is stale: run "
                                   "python scripts/refresh_docs.py")


REPO = Path(__file__).resolve().parents[1]
# The project's work items and roles are not the reader's business: the text
# names the thing (the stepping kernel, the targets), not the ticket.
JARGON = re.compile(r"\bissue\s+\d+|\bissue target\b|\bthe issue\b|\bissue's\b|\bthe lead's\b",
                    re.I)


@pytest.mark.parametrize("path", [
    REPO / "README.md", REPO / "CONTRIBUTING.md", *sorted((REPO / "docs").glob("*.md"))
], ids=lambda p: p.name)
def test_no_internal_jargon(path):
    found = [m.group(0) for m in JARGON.finditer(path.read_text())]
    assert not found, f"{path.name}: {found}"


README = (REPO / "README.md").read_text()
# What a control engineer would not say: the project's own names for things.
PROJECT_WORDS = re.compile(r"\bscorecard\b|\btwin rule\b|\bnut rattle\b|\bkernel\b|\bfloor\b",
                           re.I)


def _tables(text):
    return [m.group(0) for m in re.finditer(r"(?:^\|.*\n?)+", text, re.M)]


def _width(table):
    """Columns of a Markdown table (its header's cells; an escaped \\| is text)."""
    return len(re.split(r"(?<!\\)\|", table.splitlines()[0].strip())) - 2


def test_no_readme_table_is_wider_than_ten_columns():
    widths = [_width(t) for t in _tables(README)]
    assert len(widths) >= 3 and max(widths) <= 10, widths


def test_the_verdict_is_a_few_sentences_and_one_small_table():
    verdict = README.split("<!-- verdict -->")[1].split("<!-- /verdict -->")[0]
    tables = _tables(verdict)
    assert len(tables) == 1 and _width(tables[0]) <= 4 and len(tables[0].splitlines()) <= 8
    prose = re.sub(r"(?:^\|.*\n?)+", "", verdict, flags=re.M)
    prose = re.sub(r"\]\([^)]*\)", "]", prose)                  # link targets
    assert len(re.findall(r"\d+(?:\.\d+)?", prose)) <= 12


def test_the_readme_speaks_a_control_engineers_words():
    """Outside the quoted command output, no name only this project uses."""
    text = re.sub(r"<!-- output: .*?<!-- /output -->", "", README, flags=re.S)
    assert not PROJECT_WORDS.findall(text)


def test_contributing_names_every_function_a_native_core_defines():
    """Adding a model: the C functions CONTRIBUTING.md lists are model.h's."""
    header = (REPO / "fmu_sources" / "native" / "model.h").read_text()
    needed = set(re.findall(r"^\w+ \**(model_\w+)\(", header, re.M))
    assert len(needed) == 5
    section = (REPO / "CONTRIBUTING.md").read_text().split("## Adding a model")[1].split("\n## ")[0]
    assert needed <= set(re.findall(r"`(model_\w+)`", section))
