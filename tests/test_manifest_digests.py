"""The warm path's source fingerprint keeps each file's digest by its status between processes, and reads a file
again whenever it was written (its change time moves, whatever its size or modification time say)."""

import os
import time

import pytest

from pmdyn.codegen import keys
from pmdyn.formulations import manifest


@pytest.fixture
def tree(tmp_path, monkeypatch):
    monkeypatch.setenv("PMDYN_CACHE_DIR", str(tmp_path / "cache"))
    src = tmp_path / "pkg"
    (src / "sub").mkdir(parents=True)
    (src / "__pycache__").mkdir()
    (src / "a.py").write_text("x = 1\n")
    (src / "sub" / "b.c").write_text("int f;\n")
    (src / "__pycache__" / "a.py").write_text("ignored\n")
    (src / "notes.txt").write_text("ignored\n")
    reads = []
    real = keys._file_digest.__wrapped__

    def counted(path):
        reads.append(os.path.basename(path))
        return real(path)
    monkeypatch.setattr(keys, "_file_digest", counted)
    monkeypatch.setattr(manifest, "_SETTLED", 0.0)
    return src, reads


def _fingerprint(src):
    manifest._tree.cache_clear()                     # (a new process)
    return manifest._tree(str(src))


def test_digests_are_kept_between_processes(tree):
    src, reads = tree
    first = _fingerprint(src)
    assert sorted(reads) == ["a.py", "b.c"]
    assert _fingerprint(src) == first and len(reads) == 2          # nothing read again


def test_a_written_file_is_read_again(tree):
    src, reads = tree
    first = _fingerprint(src)
    path = src / "a.py"
    st = os.stat(path)
    time.sleep(0.01)
    path.write_text("x = 2\n")                                     # the same size ...
    os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns))            # ... and modification time
    assert _fingerprint(src) != first and reads.count("a.py") == 2
    path.write_text("x = 1\n")
    assert _fingerprint(src) == first


def test_a_new_or_removed_file_changes_the_fingerprint(tree):
    src, _ = tree
    first = _fingerprint(src)
    (src / "sub" / "c.h").write_text("")
    second = _fingerprint(src)
    assert second != first
    (src / "sub" / "c.h").unlink()
    assert _fingerprint(src) == first


def test_a_recent_file_is_not_trusted(tree, monkeypatch):
    src, reads = tree
    monkeypatch.setattr(manifest, "_SETTLED", 3600.0)              # every file is "just written"
    _fingerprint(src)
    _fingerprint(src)
    assert len(reads) == 4
