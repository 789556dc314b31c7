"""A program's answers about itself (``cc --version``, ``gsl-config --libs``) are asked once and kept, and asked
again whenever the program or the locale changes: never a stale answer."""

import os
import subprocess

import pytest

from pmdyn.codegen import probes


@pytest.fixture
def program(tmp_path, monkeypatch):
    """A shell script that counts its runs in a file and prints its version."""
    monkeypatch.setenv("PMDYN_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setattr(probes, "_MEMO", {})
    runs = tmp_path / "runs"
    script = tmp_path / "fake-config"

    def write(version, status=0):
        script.write_text(f"#!/bin/sh\necho x >> {runs}\necho {version}\nexit {status}\n")
        script.chmod(0o755)
    write("1.0")
    return script, write, lambda: len(runs.read_text().splitlines()) if runs.exists() else 0


def _new_process(monkeypatch):
    monkeypatch.setattr(probes, "_MEMO", {})


def test_asked_once_across_processes(program, monkeypatch):
    script, _, runs = program
    assert probes.answer([script, "--version"]) == "1.0\n"
    assert probes.answer([script, "--version"]) == "1.0\n"
    _new_process(monkeypatch)
    assert probes.answer([script, "--version"]) == "1.0\n"
    assert runs() == 1
    assert probes.answer([script, "--libs"]) == "1.0\n" and runs() == 2     # another question


def test_a_changed_program_is_asked_again(program, monkeypatch):
    script, write, runs = program
    assert probes.answer([script, "--version"]) == "1.0\n"
    st = os.stat(script)
    write("2.0")                                   # the same size: its modification time tells
    os.utime(script, ns=(st.st_atime_ns, st.st_mtime_ns + 10**9))
    _new_process(monkeypatch)
    assert probes.answer([script, "--version"]) == "2.0\n" and runs() == 2


def test_a_link_to_another_program_is_asked_again(program, monkeypatch, tmp_path):
    script, _, runs = program
    link = tmp_path / "cc"
    link.symlink_to(script)
    assert probes.answer([link, "--version"]) == "1.0\n"
    other = tmp_path / "other-config"
    other.write_text("#!/bin/sh\necho 3.0\n")
    other.chmod(0o755)
    link.unlink()
    link.symlink_to(other)                         # the same path now names another program
    _new_process(monkeypatch)
    assert probes.answer([link, "--version"]) == "3.0\n"


def test_the_locale_is_part_of_the_question(program, monkeypatch):
    script, _, runs = program
    monkeypatch.setenv("LC_ALL", "C")
    probes.answer([script, "--version"])
    monkeypatch.setenv("LC_ALL", "de_DE.UTF-8")
    probes.answer([script, "--version"])
    assert runs() == 2


def test_a_failure_is_not_kept(program, monkeypatch):
    script, write, runs = program
    write("broken", status=3)
    for _ in range(2):
        with pytest.raises(subprocess.CalledProcessError):
            probes.answer([script, "--version"])
        _new_process(monkeypatch)
    assert runs() == 2
    with pytest.raises(OSError):
        probes.answer([script.parent / "missing-program", "--version"])


def test_an_unwritable_cache_still_answers(program, monkeypatch, tmp_path):
    script, _, runs = program
    blocker = tmp_path / "file"
    blocker.write_text("")
    monkeypatch.setenv("PMDYN_CACHE_DIR", str(blocker / "cache"))      # below a file: cannot be created
    assert probes.answer([script, "--version"]) == "1.0\n"
