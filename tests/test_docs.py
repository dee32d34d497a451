"""The command output quoted in README.md and docs/ is what the commands print
today (scripts/refresh_docs.py regenerates it; timing figures within a factor)."""

import importlib.util
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "refresh_docs.py"
_spec = importlib.util.spec_from_file_location("refresh_docs", SCRIPT)
refresh_docs = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(refresh_docs)

QUOTED = [(path, kind, command, text) for path in refresh_docs.FILES
          for kind, command, text in refresh_docs.blocks(path.read_text())]


def test_the_figures_the_issue_names_are_quoted():
    commands = {c for _, _, c, _ in QUOTED}
    assert {"cosim run bench", "cosim validate bench", "cosim bench"} <= commands
    # the compare tables over the native twins: the same output (tests/test_flavours.py), faster
    assert {"cosim compare bench", "cosim compare bench --fmus native"} & commands


def _replay(command):
    try:
        return refresh_docs.run(command)
    except Exception as exc:     # reported by the test of that command alone
        return exc


@pytest.fixture(scope="module")
def outputs(request):
    """What each command the session selected prints: the replays run two at a
    time (each is a subprocess; the longest, the compare, overlaps the rest)."""
    commands = sorted({item.callspec.params["command"] for item in request.session.items
                       if item.module is request.module and hasattr(item, "callspec")
                       and "command" in item.callspec.params})
    with ThreadPoolExecutor(2) as pool:
        return dict(zip(commands, pool.map(_replay, commands), strict=True))


@pytest.mark.slow
@pytest.mark.docs
@pytest.mark.parametrize("path,kind,command,text", [q for q in QUOTED
                                                    if not refresh_docs.timed(q[2])],
                         ids=lambda v: v.name if isinstance(v, Path) else str(v))
def test_quoted_output_equals_the_command_output(path, kind, command, text, fmu_paths, outputs):
    if isinstance(outputs[command], Exception):
        raise outputs[command]
    fresh = refresh_docs.quote(kind, outputs[command])
    assert refresh_docs.agree(command, text, fresh), (
        f"{path.name}: the output of `{command}` changed: run python scripts/refresh_docs.py")


VALUES = [(path, command, key, spec, text) for path in refresh_docs.FILES
          for command, key, spec, text in refresh_docs.value_blocks(path.read_text())]


@pytest.mark.slow
@pytest.mark.docs
@pytest.mark.parametrize("path,command,key,spec,text", [v for v in VALUES
                                                       if not refresh_docs.timed(v[1])],
                         ids=lambda v: v.name if isinstance(v, Path) else str(v))
def test_quoted_value_equals_the_commands_figure(path, command, key, spec, text, fmu_paths,
                                                 outputs):
    if isinstance(outputs[command], Exception):
        raise outputs[command]
    fresh = refresh_docs.pick(outputs[command], key, spec)
    assert refresh_docs.value_agrees(command, text, fresh), (
        f"{path.name}: {key} of `{command}` is {fresh}, quoted {text}: "
        "run python scripts/refresh_docs.py")


def test_an_integrators_error_agrees_within_a_factor_and_nothing_else_does():
    """validate's deviations may move with the machine's numerics, by less than
    NOISE_FACTOR; its tolerance, its verdict, a signal's name and every figure of
    another command still must match exactly."""
    line = "plant.x    2.491e-11   1.008e-12  m\nmax |dx| = 2.491e-11 m <= tol 1.000e-09 m: PASS"
    agree = refresh_docs.agree
    assert agree("cosim validate bench", line, line.replace("2.491e-11", "1.211e-11"))
    assert not agree("cosim validate bench", line, line.replace("2.491e-11", "2.491e-09"))
    assert not agree("cosim validate bench", line, line.replace("1.008e-12", "0.000e+00"))
    assert not agree("cosim validate bench", line, line.replace("PASS", "FAIL"))
    assert not agree("cosim validate bench", line, line.replace("plant.x ", "plant.v "))
    assert not agree("cosim validate bench", line, line.replace("e-09 m", "e-08 m"))
    assert not agree("cosim run bench", line, line.replace("2.491e-11", "1.211e-11"))


def test_a_measurement_script_is_quoted_like_a_command():
    """``python scripts/NAME.py ...`` blocks run the repository's script with this
    Python; its e-notation figures (libcosim's clock against ours) agree within
    the factor, its other words exactly."""
    text = "<!-- table: python scripts/libcosim_agreement.py -->\n| a |\n<!-- /table -->\n"
    assert refresh_docs.blocks(text) == [("table", "python scripts/libcosim_agreement.py",
                                          "| a |\n")]
    assert refresh_docs.run("python scripts/refresh_docs.py --help").startswith("usage:")
    row = "| exact-state-paper | ftac (paper) | 8.0e-12 | `controller.u` | never | yes |"
    agree = refresh_docs.agree
    assert agree("python scripts/libcosim_agreement.py", row, row.replace("8.0e-12", "2.0e-11"))
    assert not agree("python scripts/libcosim_agreement.py", row, row.replace("8.0e-12", "9.0e-09"))
    assert not agree("python scripts/libcosim_agreement.py", row, row.replace("yes", "no"))


def test_a_wall_time_agrees_within_a_factor_and_a_stale_one_does_not():
    """The Quickstart once quoted 18.11 s for a run that took 2.1 s: caught;
    the same run on a busier machine (2.5x) is not a stale quote; a machine
    loaded past one job per core widens the factor by its load per core."""
    line = "status: ok; 25000 steps in 18.11 s wall"
    factor = refresh_docs.TIMING_FACTOR

    def agree(quoted, fresh, timing=factor):
        return refresh_docs.agree("cosim run bench", line.replace("18.11", quoted),
                                  line.replace("18.11", fresh), timing)

    assert not agree("18.11", "2.10")
    assert agree("2.10", "5.25") and agree("0.47", "2.10")
    assert not agree("0.47", "2.60")
    assert agree("18.11", "2.10", timing=2 * factor)
    assert not refresh_docs.agree("cosim run bench", line, line.replace(" in 18.11 s wall", ""),
                                  factor)
    assert refresh_docs.timing_factor() >= factor


def test_a_value_block_quotes_one_figure_of_a_json_output():
    text = ("load <!-- value: cosim bench --json | machine.load_average.0 | .0f -->9"
            "<!-- /value -->, <!-- value: cosim bench --json | a.x/a.y | .1f -->2.7"
            "<!-- /value -->x")
    assert refresh_docs.value_blocks(text) == [
        ("cosim bench --json", "machine.load_average.0", ".0f", "9"),
        ("cosim bench --json", "a.x/a.y", ".1f", "2.7")]
    # a command without arguments too (a script's table cell)
    assert refresh_docs.value_blocks(
        "<!-- value: python scripts/oil_drag_study.py | table1:-40:drag | .3g -->6.46"
        "<!-- /value -->") == [("python scripts/oil_drag_study.py", "table1:-40:drag", ".3g",
                                "6.46")]
    fresh = '{"machine": {"load_average": [1.6, 2.0]}, "a": {"x": 6.6, "y": 2.0}}'
    assert refresh_docs.pick("max |dx| = 1.211e-11 m <= tol", r"/max \|dx\| = (\S+) m/",
                             ".1e") == "1.2e-11"
    assert refresh_docs.value_agrees("cosim validate bench", "1.2e-11", "3.0e-11")
    assert not refresh_docs.value_agrees("cosim validate bench", "1.2e-11", "3.0e-09")
    assert not refresh_docs.value_agrees("cosim run bench", "0.156", "0.157")
    tables = ("| controller | settling_mean [s] | load_peak [mm] |\n|---|---|---|\n"
              "| time-optimal bound | 0.1245 | n/a |\n| ftac | 0.3718 | 0.0214 |\n\nand\n"
              "| controller | x [1] |\n|---|---|\n| ftac | 2 |\n")
    pick = refresh_docs.pick
    assert pick(tables, "table1:time-optimal bound:settling_mean", ".3f") == "0.125"  # half up
    assert pick(tables, "table1:ftac:settling_mean/table1:time-optimal bound:settling_mean",
                ".2f") == "2.99"
    assert pick(tables, "table2:ftac:x", ".0f") == "2"
    with pytest.raises(KeyError):
        pick(tables, "table1:pid:settling_mean", ".3f")
    assert refresh_docs.revalue(text, {"cosim bench --json": fresh}) == text.replace(
        ">9<", ">2<").replace(">2.7<", ">3.3<")
    assert refresh_docs.revalue(text, {}) == text


@pytest.mark.docs
def test_every_value_block_names_a_figure_its_command_prints():
    """A renamed JSON key would leave a figure no refresh can reach: each value
    block's key is looked up in a fresh output of its command (the benchmark in
    its short form: the same keys, other figures)."""
    values = [(path.name, c, k, f) for path in refresh_docs.FILES
              for c, k, f, _ in refresh_docs.value_blocks(path.read_text())]
    bench = [(name, key, spec) for name, c, key, spec in values if c == "cosim bench --json"]
    assert bench and {c for _, c, _, _ in values if refresh_docs.timed(c)} == {
        "cosim bench --json"}   # the others are replayed by test_quoted_value_equals_...
    fresh = refresh_docs.run("cosim bench --short --json")
    for name, key, spec in bench:
        assert float(refresh_docs.pick(fresh, key, spec)) >= 0, name


def test_masking_hides_only_the_timing():
    line = "status: ok; 25000 steps in 2.43 s wall"
    assert refresh_docs.masked(line) == refresh_docs.masked(line.replace("2.43", "9.99"))
    assert refresh_docs.masked(line) != refresh_docs.masked(line.replace("25000", "25001"))


def test_table_quotes_pick_the_nth_table():
    out = "head\n| a |\n|---|\n| 1 |\n\ntext\n| b |\n|---|\n| 2 |\nwrote x\n"
    assert refresh_docs.quote("table", out) == "| a |\n|---|\n| 1 |\n"
    assert refresh_docs.quote("table 2", out) == "| b |\n|---|\n| 2 |\n"
    assert refresh_docs.quote("table 3", out) == ""


def test_a_column_shared_by_several_headers_is_named_whole_without_its_unit():
    """"settle [s] p50" and "settle [s] p95" share "settle": "settle p95" names
    the second, in a cell key and in a table mark (the label keeps the unit)."""
    out = ("| controller | runs | settle [s] p50 | settle [s] p95 | meets spec [%] |\n"
           "|---|---|---|---|---|\n| ftac | 200 | 0.151 | 0.184 | 100 |\n"
           "| adaptive | 200 | 0.362 | 0.419 | 2 |\n")
    assert refresh_docs.pick(out, "table1:adaptive:settle p95", ".3f") == "0.419"
    assert refresh_docs.pick(out, "table1:ftac:settle", ".3f") == "0.151"   # the first
    assert refresh_docs.pick(out, "table1:ftac:meets spec", ".0f") == "100"
    assert refresh_docs.quote("table {settle p95=p95, meets spec}", out) == (
        "| controller | p95 [s] | meets spec [%] |\n|---|---|---|\n| ftac | 0.184 | 100 |\n"
        "| adaptive | 0.419 | 2 |\n")
    with pytest.raises(KeyError, match="no cell"):
        refresh_docs.pick(out, "table1:ftac:settle p99", ".3f")


def test_a_table_quote_can_pick_and_name_columns():
    """A page quotes a narrow table of a wide output: the first column and the
    picked ones in the mark's order, a label in place of a name, the unit kept;
    a column the output lacks is an error, not a silently shorter table."""
    out = ("| controller | a_mean [s] | b [mm] | c [%] |\n|---|---|---|---|\n"
           "| ftac | 0.1 | 2 | 3 |\n| pid | 0.2 | 4 | 6 |\n")
    assert refresh_docs.quote("table {c, a_mean=settling}", out) == (
        "| controller | c [%] | settling [s] |\n|---|---|---|\n| ftac | 3 | 0.1 |\n"
        "| pid | 6 | 0.2 |\n")
    with pytest.raises(KeyError, match="'d'"):
        refresh_docs.quote("table {d}", out)
    mark = ("<!-- table 2 {b=travel}: cosim compare bench -->\n| old |\n"
            "<!-- /table 2 -->\n")
    assert refresh_docs.blocks(mark) == [("table 2 {b=travel}", "cosim compare bench",
                                          "| old |\n")]
    assert refresh_docs.refresh(mark, {"cosim compare bench": "x\n| y |\n\n" + out}) == (
        "<!-- table 2 {b=travel}: cosim compare bench -->\n| controller | travel [mm] |\n"
        "|---|---|\n| ftac | 2 |\n| pid | 4 |\n<!-- /table 2 -->\n")


@pytest.mark.parametrize("path", refresh_docs.FILES, ids=lambda p: p.name)
def test_fmu_counts_come_from_the_registry(path):
    """Every ``fmus`` block of a page says what the registry discovers today."""
    text = path.read_text()
    assert refresh_docs.recount(text) == text, (
        f"{path.name}: an FMU count or list is stale: run python scripts/refresh_docs.py")


def test_an_fmu_count_follows_the_registry(monkeypatch):
    """The block is the registry's count in words, not a number kept by hand."""
    from cosim.setup import registry as registry_mod
    mark = "the <!-- fmus: count -->two<!-- /fmus --> FMUs (<!-- fmus: names -->x<!-- /fmus -->)"
    reg = registry_mod.registry()
    models = dict(list(reg.models.items())[:3])
    monkeypatch.setattr(registry_mod, "registry", lambda: registry_mod.Registry(models))
    assert refresh_docs.recount(mark) == ("the <!-- fmus: count -->three<!-- /fmus --> FMUs "
                                          "(<!-- fmus: names -->" + ", ".join(
                                              f"`{n}`" for n in models) + "<!-- /fmus -->)")


def test_a_verdict_exit_is_quoted_and_any_other_failure_is_an_error(monkeypatch):
    """`cosim validate` exits 1 when a figure misses its tolerance: that table is
    what a page quotes; exit 1 of another command, or 2 of validate, is an error."""
    import subprocess

    def fake(code, out):
        return lambda *a, **k: subprocess.CompletedProcess(a, code, out, "why")
    monkeypatch.setattr(refresh_docs.subprocess, "run", fake(1, "rows\n1 of 3: FAIL\n"))
    assert refresh_docs.run("cosim validate --against measured") == "rows\n1 of 3: FAIL\n"
    with pytest.raises(RuntimeError, match="exited 1"):
        refresh_docs.run("cosim compare bench")
    monkeypatch.setattr(refresh_docs.subprocess, "run", fake(2, ""))
    with pytest.raises(RuntimeError, match="exited 2"):
        refresh_docs.run("cosim validate --against measured")
