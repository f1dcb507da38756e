"""Provenance of result files: the machine text, and the time a build records."""
import platform
import subprocess

import pytest

from cruisefmu.errors import UserError
from cruisefmu.provenance import build_time, machine, source_date_epoch


def test_machine_is_the_platform_text_of_the_standard_library():
    """The record names the machine as platform.platform() does (without its subprocess)."""
    assert machine() == platform.platform()


def _git(root, *args):
    subprocess.run(["git", "-C", str(root), *args], check=True, capture_output=True)


@pytest.fixture
def checkout(tmp_path, monkeypatch):
    """A git checkout with one commit dated 2026-06-17 10:00:00 UTC."""
    monkeypatch.delenv("SOURCE_DATE_EPOCH", raising=False)
    (tmp_path / "a.txt").write_text("a\n")
    _git(tmp_path, "init", "-q")
    _git(tmp_path, "add", "a.txt")
    monkeypatch.setenv("GIT_COMMITTER_DATE", "1781690400 +0000")
    _git(tmp_path, "-c", "user.name=t", "-c", "user.email=t@example.org", "commit", "-q", "-m", "a")
    return tmp_path


def test_a_build_of_a_clean_checkout_records_its_commits_date(checkout):
    assert source_date_epoch(checkout) == 1781690400
    assert build_time(checkout) == "2026-06-17T10:00:00Z"
    (checkout / "untracked.txt").write_text("not part of the commit, not part of a build\n")
    assert source_date_epoch(checkout) == 1781690400


def test_a_build_with_uncommitted_changes_records_now_and_source_date_epoch_wins(checkout,
                                                                             monkeypatch):
    (checkout / "a.txt").write_text("changed\n")
    assert source_date_epoch(checkout) is None
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "0")
    assert build_time(checkout) == "1970-01-01T00:00:00Z"
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "yesterday")
    with pytest.raises(UserError, match="SOURCE_DATE_EPOCH='yesterday': expected a whole number"):
        source_date_epoch(checkout)
