"""The repository stands alone: no tracked file reads or cites a path outside it, and the shipped data loads.

A reader's clone has nothing beside it, so a path that climbs out of the repository (``../../somewhere``), an
absolute path of the machine the book was written on, or a pointer into the authors' reference folder would break
the build or leave a citation that no reader can follow.
"""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import numpy as np
import pytest

from pmdyn import data

TOP = Path(__file__).resolve().parents[1]
TEXT_SUFFIXES = {".py", ".ipynb", ".md", ".yml", ".yaml", ".toml", ".cfg", ".txt", ".json", ".bib", ".sh", ".css",
                 ".js", ".html", ""}
# Spelled in pieces so that this file does not match itself.
FORBIDDEN = [re.compile(p) for p in (r"\bshared" + r"/(reference|notes|thesis|hooks)\b", r"/work" + r"/",
                                      r"/root" + r"/", r"(?<![\w/-])conventions" + r"\.md\b", r"\.mirror" + r"/")]
CLIMB = re.compile(r"(?<![\w.])((?:\.\./)+)[\w.-]+")


def tracked_files() -> list[Path]:
    try:
        out = subprocess.run(["git", "ls-files", "-z"], cwd=TOP, capture_output=True, check=True, text=True).stdout
        names = [n for n in out.split("\0") if n]
    except (OSError, subprocess.CalledProcessError):           # an exported tree without git: walk it
        skip = {".git", ".venv", "_build", "node_modules", ".pytest_cache", "__pycache__"}
        names = [str(p.relative_to(TOP)) for p in TOP.rglob("*")
                 if p.is_file() and not skip.intersection(p.relative_to(TOP).parts)]
    return [TOP / n for n in names if (TOP / n).suffix in TEXT_SUFFIXES and (TOP / n).is_file()]


def test_tracked_files_stay_inside_the_repository():
    offences = []
    for path in tracked_files():
        if path == Path(__file__).resolve() or path.stat().st_size > 5_000_000:
            continue
        text = path.read_text(encoding="utf-8", errors="replace")
        for lineno, line in enumerate(text.splitlines(), 1):
            for pattern in FORBIDDEN:
                if pattern.search(line):
                    offences.append(f"{path.relative_to(TOP)}:{lineno}: {pattern.pattern!r} in {line.strip()[:120]}")
            for match in CLIMB.finditer(line):
                depth = match.group(1).count("../")
                # a relative path is read from the file's folder, from book/ (where the notebooks run) or the top
                inside = any(len(base.relative_to(TOP).parts) >= depth for base in (path.parent, TOP / "book"))
                if not inside:
                    offences.append(f"{path.relative_to(TOP)}:{lineno}: {match.group(0)!r} leaves the repository")
    assert not offences, "tracked files refer to paths outside the repository:\n" + "\n".join(offences)


def test_the_check_catches_an_outside_path(tmp_path):
    """The patterns above do match what they are meant to catch (the test can fail)."""
    samples = ['np.loadtxt("../../' + 'shared/reference/x.dat")', "see /work" + "/shared/notes"]
    assert all(any(p.search(s) for p in FORBIDDEN) for s in samples)
    match = CLIMB.search('open("../../elsewhere/file.txt")')
    assert match and match.group(1).count("../") == 2


def test_companion_free_fall_loads_with_its_shape_and_physics():
    ff = data.companion_freefall()
    assert ff.t.shape == (100,) and ff.pose.shape == (100, 6) and ff.rates.shape == (100, 6)
    assert np.allclose(ff.t, np.arange(1, 101) / 100)
    # a free fall from rest: z falls as g t^2 / 2 while the platform is above the base (first 0.1 s)
    early = ff.t <= 0.1
    assert np.allclose(ff.pose[early, 2], 1.1 - 0.5 * 9.81 * ff.t[early] ** 2, atol=2e-3)
    assert np.allclose(ff.rates[early, 2], -9.81 * ff.t[early], rtol=0.05)


@pytest.mark.parametrize("program", sorted(data.TIMED_PROGRAMS))
def test_companion_timings_load(program):
    times = data.companion_timings(program)
    assert times.shape == (1000,) and np.all(times > 0) and np.all(times < 5)


def test_companion_means_are_the_thesis_reference_values():
    """The thesis's companion means (Table 6.2 discussion): 0.795, 0.777, 0.721, 0.0695, 0.0416, 0.0684 s."""
    expected = {"configuration": 0.795, "actuator": 0.777, "task": 0.721, "extended-actuator": 0.0695,
                "extended-task": 0.0416, "six-rss": 0.0684}
    for program, mean in expected.items():
        assert abs(data.companion_timings(program).mean() - mean) < 5e-4, program   # means printed to 3 digits


def test_companion_files_match_their_recorded_git_blobs():
    """The README records each file's git blob hash at the source commit; the shipped bytes are those."""
    import hashlib

    readme = (Path(data.__file__).parent / "companion" / "README.md").read_text(encoding="utf-8")
    recorded = dict(re.findall(r"`([\w.-]+\.(?:csv|dat))`[^\n]*?`([0-9a-f]{40})`", readme))
    assert len(recorded) == 10, recorded
    for name, blob in recorded.items():
        content = data.companion_file(name).read_bytes()
        assert hashlib.sha1(b"blob %d\0" % len(content) + content).hexdigest() == blob, name


def test_unknown_names_are_errors():
    with pytest.raises(KeyError, match="known"):
        data.companion_timings("nonexistent")
    with pytest.raises(FileNotFoundError, match="shipped"):
        data.companion_file("nonexistent.dat")


def test_every_embedded_scene_page_is_in_the_repository():
    """Each 3D scene a chapter embeds is a committed page, so a build from stored outputs shows it too."""
    scenes = TOP / "book" / "_extra" / "scenes"
    tracked = {p.resolve() for p in tracked_files()}
    embedded = set()
    for nb in (TOP / "book").glob("*.ipynb"):
        embedded |= set(re.findall(r'src=\\?"\.\./scenes/([\w.-]+\.html)\\?"', nb.read_text(encoding="utf-8")))
    assert len(embedded) >= 5, embedded
    missing = sorted(name for name in embedded if (scenes / name).resolve() not in tracked)
    assert not missing, f"scene pages embedded by the chapters but not committed in book/_extra/scenes: {missing}"
