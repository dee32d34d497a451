"""The interface tables of docs/fmus.md are what the FMUs declare, and the
README and docs speak to their readers."""

import re
from decimal import Decimal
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
    # at most 8 columns (issue 33: the laws and the bound within limits side by side)
    assert len(tables) == 1 and _width(tables[0]) <= 8 and len(tables[0].splitlines()) <= 8
    prose = re.sub(r"<!--.*?-->", "", verdict, flags=re.S)   # (marks a reader does not see)
    prose = re.sub(r"(?:^\|.*\n?)+", "", prose, flags=re.M)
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
    # five for every model, eight more for one that offers Model Exchange (under NSTATES)
    assert len({f for f in needed if not f.startswith("model_me_")}) == 5
    assert len({f for f in needed if f.startswith("model_me_")}) == 8
    section = (REPO / "CONTRIBUTING.md").read_text().split("## Adding a model")[1].split("\n## ")[0]
    assert needed <= set(re.findall(r"`(model_\w+)`", section))


def test_the_verdict_table_is_the_scorecard_rounded_half_up_with_the_best_in_bold():
    """scripts/verdict_table.py (the verdict's generated table): printed digits
    rounded half up (0.1345 s -> 0.135 s, never 0.134 by binary rounding), kN
    from N, two significant digits for the offset, the lowest of a row bold
    (each of a tie); settling ties within two steps or the larger seed spread;
    the worst rows from the records; the bound within limits as the last column."""
    import importlib.util
    spec = importlib.util.spec_from_file_location("verdict_table",
                                                  REPO / "scripts" / "verdict_table.py")
    vt = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(vt)
    assert str(vt.rounded("0.1345", 1, ("places", 3))) == "0.135"
    assert str(vt.rounded("2036", Decimal("0.001"), ("places", 2))) == "2.04"
    assert str(vt.rounded("0.01043", 1, ("digits", 2))) == "0.010"
    columns = sorted({column for _, source, column, *_ in vt.ROWS if source == "nominal"})
    head = "| controller | " + " | ".join(f"{c} [u]" for c in columns) + " |\n"
    head += "|---|" + "---|" * len(columns) + "\n"
    nominal = {"settling_mean": ("0.1420", "0.1438", "0.1345", "0.1600"),
               "engage_speed_max": ("0.05549", "0.0591", "0.05549", "0.07"),
               "peak_force_max": ("1647", "1726", "2036", "2500"),
               "energy_mean": ("20.24", "28.17", "24.23", "30")}
    body = "".join(f"| {p} | " + " | ".join(nominal[c][i] for c in columns) + " |\n"
                   for i, (p, _) in enumerate(vt.LAWS))
    bound = f"| {vt.BOUND} | " + " | ".join(
        {"settling_mean": "0.1125", "engage_speed_max": "0.39", "peak_force_max": "2970",
         "energy_mean": "38.6"}.get(c, "n/a") for c in columns)
    output = head + bound + " |\n\nscorecard:\n" + head + body
    records = [{"settling_max_ideal": 0.166, "peak_force_max": 2520.0,
                "seed_best": [0.14, 0.15, 0.141]},   # a 10 ms spread: ties the PID's 7.5 ms gap
               {"settling_max_ideal": 0.153, "peak_force_max": 2270.0, "seed_best": [0.14]},
               {"settling_max_ideal": 0.157, "peak_force_max": 2540.0,
                "seed_best": [0.134, 0.135, 0.1345]},
               {"settling_max_ideal": 0.2, "peak_force_max": 2600.0, "seed_best": [0.16, 0.2]}]
    found = vt.tables(output)
    table = vt.table(found[1], found[0][vt.BOUND], records).splitlines()
    assert table[0].endswith("| cascade | bound within limits |")
    assert table[2] == "| settling time (2 %) | **0.142 s** | 0.144 s | **0.135 s** " \
                       "| **0.160 s** | 0.113 s |"   # the cascade's 40 ms spread ties it too
    assert table[3] == "| worst tuning variant: settling | 0.166 s | **0.153 s** | 0.157 s " \
                       "| 0.200 s | - |"
    assert table[4] == "| sleeve speed at engagement | **0.055 m/s** | 0.059 m/s " \
                       "| **0.055 m/s** | 0.070 m/s | 0.390 m/s |"
    assert table[5] == "| peak axial force | **1.65 kN** | 1.73 kN | 2.04 kN | 2.50 kN | 2.97 kN |"
    assert table[6] == "| worst tuning variant: peak force | 2.52 kN | **2.27 kN** | 2.54 kN " \
                       "| 2.60 kN | - |"
    assert table[7] == "| energy per shift | **20.2 J** | 28.2 J | 24.2 J | 30.0 J | 38.6 J |"
    # bold: not beaten by any law, not "tied with the fastest": a fastest law with a wide
    # spread ties with all, yet the conventional law here beats the PID by more than both
    # of theirs
    figures = [Decimal(f) for f in ("0.192", "0.194", "0.222", "0.201")]
    spreads = [{"seed_best": [b, b + w]} for b, w in ((0.18, 0.105), (0.18, 0.017),
                                                     (0.2, 0.0105), (0.19, 0.0046))]
    assert vt.best_cells("settling_mean", figures, spreads) == {0, 1, 3}