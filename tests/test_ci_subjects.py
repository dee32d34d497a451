""".ci/check-subjects: CI refuses a commit subject over 72 characters after the
recorded baseline, leaves the older history alone, and skips with a message
where the baseline is not in the clone."""

import shutil
import subprocess
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[1] / ".ci" / "check-subjects"

pytestmark = pytest.mark.skipif(shutil.which("git") is None, reason="needs git")


def git(repo, *args):
    return subprocess.run(["git", "-C", str(repo), *args], check=True, capture_output=True,
                          text=True).stdout.strip()


def commit(repo, subject):
    git(repo, "-c", "user.name=t", "-c", "user.email=t@t", "commit", "-q", "--allow-empty",
        "-m", subject)
    return git(repo, "rev-parse", "HEAD")


@pytest.fixture
def repo(tmp_path):
    repo = tmp_path / "repo"
    (repo / ".ci").mkdir(parents=True)
    shutil.copy2(SCRIPT, repo / ".ci" / "check-subjects")
    git(repo, "init", "-q")
    commit(repo, "an old subject that was written before the rule had its check, far too long")
    (repo / ".ci" / "subject-baseline").write_text(commit(repo, "the baseline") + "\n")
    return repo


def check(repo):
    return subprocess.run([str(repo / ".ci" / "check-subjects")], capture_output=True, text=True)


def test_new_subjects_within_72_characters_pass_whatever_came_before(repo):
    commit(repo, "x" * 72)
    proc = check(repo)
    assert proc.returncode == 0, proc.stderr
    assert "1 after the baseline" in proc.stdout


def test_a_longer_new_subject_fails_naming_it(repo):
    commit(repo, "é" * 72)                    # characters, not bytes
    commit(repo, "y" * 73)
    proc = check(repo)
    assert proc.returncode == 1
    assert "(73 characters): " + "y" * 73 in proc.stderr and "é" not in proc.stderr


def test_a_clone_without_the_baseline_skips_with_a_message(repo):
    (repo / ".ci" / "subject-baseline").write_text("0" * 40 + "\n")
    proc = check(repo)
    assert proc.returncode == 0
    assert "subject check skipped" in proc.stdout and "not in this clone" in proc.stdout
