"""Execute one chapter and build the book around it: `make chapter NB=book/01-introduction.ipynb`.

Only NB is executed; the other chapters are rendered from their stored (committed) outputs, so numbering,
citations and cross-references stay those of the full book and the build stays strict (-W -n). A notebook
that is not in _toc.yml yet (a chapter in the making) is appended to the first part of a temporary toc.
Output: _build/chapter/_build/html (the full build in _build/html is left alone).
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import yaml

from execute import absolute_extensions, toc_files as _toc_files

TOP = Path(__file__).resolve().parents[1]
OUT = TOP / "_build" / "chapter"


def main(argv: list[str]) -> int:
    if len(argv) != 1:
        print("usage: python tools/chapter.py book/NN-topic.ipynb", file=sys.stderr)
        return 2
    notebook = (TOP / argv[0]).resolve()
    if notebook.suffix != ".ipynb" or not notebook.is_file():
        print(f"no such notebook: {argv[0]}", file=sys.stderr)
        return 2
    rel = notebook.relative_to(TOP).as_posix()
    docname = rel.removesuffix(".ipynb")

    config = yaml.safe_load((TOP / "_config.yml").read_text(encoding="utf-8"))
    others = sorted(p.relative_to(TOP).as_posix() for p in (TOP / "book").glob("*.ipynb") if p != notebook)
    config.setdefault("execute", {})["exclude_patterns"] = others
    absolute_extensions(config)          # the copy lives in _build/chapter

    toc = yaml.safe_load((TOP / "_toc.yml").read_text(encoding="utf-8"))
    if docname not in _toc_files(toc):
        print(f"{rel} is not in _toc.yml yet: appended to the first part of a temporary toc")
        if "parts" in toc:
            toc["parts"][0].setdefault("chapters", []).append({"file": docname})
        else:
            toc.setdefault("chapters", []).append({"file": docname})

    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / "_config.yml").write_text(yaml.safe_dump(config, sort_keys=False), encoding="utf-8")
    (OUT / "_toc.yml").write_text(yaml.safe_dump(toc, sort_keys=False), encoding="utf-8")
    command = [
        str(Path(sys.executable).with_name("jupyter-book")), "build", str(TOP),
        "--config", str(OUT / "_config.yml"), "--toc", str(OUT / "_toc.yml"),
        "--path-output", str(OUT), "-W", "-n", "--keep-going",
    ]
    status = subprocess.call(command, cwd=TOP)
    if status == 0:
        print(f"\nOpen the chapter: {OUT / '_build' / 'html' / (docname + '.html')}")
    return status


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
