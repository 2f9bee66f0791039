"""Credential files: what `cross credentials make` writes, and what a session refuses to read."""

from __future__ import annotations

import os
import stat
import subprocess
import sys

import pytest

from cross import security
from cross.config import ConfigError, SessionConfig
from cross.session import zenoh_config


def test_every_user_gets_a_private_file_and_the_hub_a_dictionary_of_all(creds):
    users = ["blue", "red", "sim", "observer"]
    assert security.users_in(security.users_path(creds)) == users
    for user in users:
        path = security.credential_path(creds, user)
        assert stat.S_IMODE(path.stat().st_mode) == 0o600
        name, password = security.read_credential(path)
        assert name == user and len(password) >= 24
    assert stat.S_IMODE(security.users_path(creds).stat().st_mode) == 0o600
    assert security.teams_in(security.users_path(creds)) == ["blue", "red"]


def test_passwords_differ_between_users_and_between_folders(tmp_path):
    security.make_credentials(tmp_path / "a", ["blue"])
    security.make_credentials(tmp_path / "b", ["blue"])
    first = security.read_credential(security.credential_path(tmp_path / "a", "blue"))[1]
    second = security.read_credential(security.credential_path(tmp_path / "b", "blue"))[1]
    sim = security.read_credential(security.credential_path(tmp_path / "a", "sim"))[1]
    assert len({first, second, sim}) == 3


def test_a_credential_readable_by_others_is_refused_with_the_fix(creds):
    path = security.credential_path(creds, "blue")
    os.chmod(path, 0o644)
    with pytest.raises(ConfigError, match=r"readable by others \(mode 0644\): chmod 600"):
        security.read_credential(path)
    with pytest.raises(ConfigError, match="readable by others"):
        zenoh_config(SessionConfig(credentials=str(path)))


@pytest.mark.parametrize("text", ["", "blue\n", "blue:\n", ":secret\n", "blue:a\nred:b\n"])
def test_a_malformed_credential_is_refused_naming_the_file(tmp_path, text):
    path = tmp_path / "bad.cred"
    path.write_text(text)
    os.chmod(path, 0o600)
    with pytest.raises(ConfigError, match=r"bad\.cred: credential file: expected one line `user:password`"):
        security.read_credential(path)


def test_a_missing_credential_says_how_to_make_one(tmp_path):
    with pytest.raises(ConfigError, match="no such credential file.*cross credentials make"):
        security.read_credential(tmp_path / "nope.cred")


def test_a_malformed_users_file_names_the_line(tmp_path):
    path = tmp_path / "users.txt"
    path.write_text("blue:x\nred\n")
    os.chmod(path, 0o600)
    with pytest.raises(ConfigError, match=r"users\.txt: line 2: expected `user:password`"):
        zenoh_config(SessionConfig(mode="router", users=str(path)))


def test_cli_writes_the_folder_and_refuses_a_reserved_team_with_exit_2(tmp_path):
    out = tmp_path / "team-creds"
    done = subprocess.run([sys.executable, "-m", "cross.cli", "credentials", "make", "--team", "blue",
                           "--out", str(out)], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert sorted(p.name for p in out.iterdir()) == ["blue.cred", "observer.cred", "sim.cred", "users.txt"]
    bad = subprocess.run([sys.executable, "-m", "cross.cli", "credentials", "make", "--team", "sim",
                          "--out", str(tmp_path / "x")], capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2
    assert bad.stderr.strip() == "error: team 'sim' is reserved: choose another team name"
