"""The writes cosim.engine.files adds for the modules that used to write by
hand: each puts a file in place whole or not at all, or says it is scratch,
and turns an OSError into a WriteError naming the file (one line, exit 2)."""

import os
import stat

import pytest

from cosim.engine import files


def test_install_renames_a_built_file_into_place(tmp_path):
    built = tmp_path / "scratch" / "a.so"
    built.parent.mkdir()
    built.write_bytes(b"new")
    (tmp_path / "a.so").write_bytes(b"old")
    assert files.install(built, tmp_path / "a.so").read_bytes() == b"new"
    assert not built.exists()


def test_install_into_a_missing_folder_is_one_line_naming_the_target(tmp_path):
    built = tmp_path / "a.so"
    built.write_bytes(b"x")
    with pytest.raises(files.WriteError, match=r"cannot write .*nowhere/a\.so: no such") as err:
        files.install(built, tmp_path / "nowhere" / "a.so")
    assert err.value.exit_code == 2


def test_staged_files_are_published_together_or_discarded(tmp_path):
    trace, doc = tmp_path / "t.csv", tmp_path / "t.json"
    with files.open_staged(trace) as fh:
        fh.write("a\n")
    with files.open_staged(doc) as fh:
        fh.write("{}\n")
    assert not trace.exists() and files.staged(trace).name.startswith(".t.csv.tmp-")
    files.publish(trace, doc)
    assert trace.read_text() == "a\n" and doc.read_text() == "{}\n"
    left = files.staged(tmp_path / "u.csv")
    files.discard(tmp_path / "u.csv")
    assert not left.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["t.csv", "t.json"]


def test_publish_tree_copies_a_folder_whole_and_keeps_one_already_there(tmp_path):
    src = tmp_path / "src"
    (src / "sub").mkdir(parents=True)
    (src / "sub" / "f.h").write_text("x")
    final = tmp_path / "cache" / "9.9" / "lib"
    assert (files.publish_tree(src, final) / "sub" / "f.h").read_text() == "x"
    (src / "sub" / "f.h").unlink()           # (a hard link of the copy's: a new file)
    (src / "sub" / "f.h").write_text("changed")
    files.publish_tree(src, final)          # another process's complete copy: kept
    assert (final / "sub" / "f.h").read_text() == "x"
    assert sorted(p.name for p in final.parent.iterdir()) == ["lib"]   # no temporary left


def test_publish_tree_where_nothing_can_be_written_is_a_write_error(tmp_path):
    (tmp_path / "file").write_text("")
    with pytest.raises(files.WriteError):
        files.publish_tree(tmp_path, tmp_path / "file" / "lib")


def test_scratch_writes_say_which_file_could_not_be_written(tmp_path):
    with files.scratch_open(tmp_path / "log.txt") as fh:
        fh.write(b"x")
    with pytest.raises(files.WriteError, match="missing/log.txt"):
        files.scratch_open(tmp_path / "missing" / "log.txt")
    first, second = (files.scratch_new(tmp_path, "inputs_", ".txt") for _ in range(2))
    assert first != second and first.name.startswith("inputs_") and first.stat().st_size == 0
    copy = files.copy_tree(tmp_path, tmp_path.parent / f"{tmp_path.name}-copy")
    assert (copy / "log.txt").read_bytes() == b"x"


def test_a_channel_is_new_and_private(tmp_path):
    fd = files.channel(tmp_path / "report.jsonl")
    try:
        os.write(fd, b"{}\n")
    finally:
        os.close(fd)
    assert stat.S_IMODE((tmp_path / "report.jsonl").stat().st_mode) == 0o600
    with pytest.raises(files.WriteError, match="report.jsonl: file exists"):
        files.channel(tmp_path / "report.jsonl")
