"""Execute every notebook of the book on several workers, ahead of the HTML build: `make book` runs it.

    python tools/execute.py [--jobs N]

A Jupyter Book build executes its notebooks one after the other. Here every notebook listed in _toc.yml is
executed afresh -- the same way MyST-NB executes it (``jupyter_cache``'s ``single_nb_execution``, in ``book/``,
the timeout and error settings of _config.yml) -- on N worker processes (default: the number of CPUs), the
longest first, and the executed notebooks are put into a notebook cache made new for this build
(``_build/.jupyter_cache``) and, as the kernel left them, into ``_build/executed/`` (which the check of the
stored outputs reads: the cache hands MyST-NB a merged copy). The book is then built with a copy of _config.yml that reads the executions from
that cache (``execute_notebooks: cache``), written to ``_build/config/_config.yml``; nothing is executed twice,
and the pages state each notebook's own run time. _config.yml itself keeps ``execute_notebooks: force``, so a
plain ``jupyter-book build .`` still executes everything from scratch and no cache can serve a stale result.

A notebook that fails stops the build: its traceback is printed and the exit status is 1.
"""

from __future__ import annotations

import argparse
import concurrent.futures as futures
import datetime
import json
import os
import shutil
import sys
import time
from pathlib import Path

import nbformat
import yaml

TOP = Path(__file__).resolve().parents[1]
BUILD = TOP / "_build"
CACHE = BUILD / ".jupyter_cache"
CONFIG = BUILD / "config" / "_config.yml"
EXECUTED = BUILD / "executed"      # each executed notebook as the kernel left it (tests/test_executed_outputs.py)


def toc_files(node) -> list[str]:
    """The documents of a _toc.yml structure, in order."""
    files = []
    if isinstance(node, dict):
        if "file" in node:
            files.append(node["file"])
        for value in node.values():
            files += toc_files(value)
    elif isinstance(node, list):
        for item in node:
            files += toc_files(item)
    return files


def notebooks() -> list[Path]:
    """The book's notebooks, in the order of _toc.yml."""
    toc = yaml.safe_load((TOP / "_toc.yml").read_text(encoding="utf-8"))
    docs = [toc["root"], *toc_files(toc)]
    return [TOP / f"{doc}.ipynb" for doc in docs if (TOP / f"{doc}.ipynb").is_file()]


def stored_seconds(nb) -> float:
    """How long the stored outputs took to compute (the span of the cells' recorded execution times), 0 if
    unknown: only the order of the work depends on it."""
    stamps = []
    for cell in nb.cells:
        run = cell.get("metadata", {}).get("execution", {})
        for key in ("iopub.execute_input", "shell.execute_reply"):
            if key in run:
                try:
                    stamps.append(datetime.datetime.fromisoformat(run[key].replace("Z", "+00:00")))
                except ValueError:
                    pass
    return (max(stamps) - min(stamps)).total_seconds() if len(stamps) > 1 else 0.0


FIGURE_LOG_ENV = "PMDYN_FIGURE_LOG"      # what pmdyn.plotting.save_figure appends each saved figure to


def figure_log(notebook: Path) -> Path:
    """Where the figures an execution saved are logged: beside the executed notebook, ``NAME.figures.jsonl``."""
    return (EXECUTED / notebook.relative_to(TOP)).with_suffix(".figures.jsonl")


def _execute(path: str, timeout, allow_errors) -> tuple[str, str, float, str | None]:
    """In a worker: execute one notebook as MyST-NB does; (path, executed notebook, seconds, traceback)."""
    from jupyter_cache.executors.utils import single_nb_execution

    nb = nbformat.read(path, as_version=4)
    # the figures it saves, logged for the build's data links (book/_ext/pmdyn_report.py reads the log)
    log = figure_log(Path(path))
    log.parent.mkdir(parents=True, exist_ok=True)
    log.unlink(missing_ok=True)
    os.environ[FIGURE_LOG_ENV] = str(log)
    result = single_nb_execution(nb, cwd=str(Path(path).parent), timeout=timeout, allow_errors=allow_errors,
                                 meta_override=True)
    error = None if result.err is None else (result.exc_string or repr(result.err))
    return path, nbformat.writes(nb), result.time, error


def build_config(config: dict) -> dict:
    """_config.yml for the build that reads this run's executions: cache mode, this cache, local extensions'
    folders absolute (the copy lives in _build/config)."""
    config = json.loads(json.dumps(config))
    execute = config.setdefault("execute", {})
    execute["execute_notebooks"] = "cache"
    execute["cache"] = str(CACHE)
    return absolute_extensions(config)


def absolute_extensions(config: dict) -> dict:
    """``config`` (a parsed _config.yml) with its local extensions' folders made absolute, for a copy of it that
    lives in another folder (they are read relative to the configuration file)."""
    local = config.get("sphinx", {}).get("local_extensions") or {}
    for name, folder in local.items():
        local[name] = str((TOP / folder).resolve())
    return config


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="worker processes (default: CPUs)")
    args = ap.parse_args(argv)

    from jupyter_cache import get_cache
    from jupyter_cache.base import CacheBundleIn

    config = yaml.safe_load((TOP / "_config.yml").read_text(encoding="utf-8"))
    execute = config.get("execute", {})
    timeout, allow_errors = execute.get("timeout", 30), bool(execute.get("allow_errors", False))
    if execute.get("run_in_temp"):
        raise SystemExit("tools/execute.py runs notebooks in their folder: run_in_temp must be false")

    shutil.rmtree(CACHE, ignore_errors=True)
    shutil.rmtree(EXECUTED, ignore_errors=True)
    cache = get_cache(str(CACHE))
    paths = notebooks()
    uri = {str(p): cache.add_nb_to_project(str(p)).uri for p in paths}
    order = sorted(paths, key=lambda p: -stored_seconds(nbformat.read(p, as_version=4)))

    t0 = time.perf_counter()
    failed = []
    with futures.ProcessPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        jobs = [pool.submit(_execute, str(p), timeout, allow_errors) for p in order]
        for job in futures.as_completed(jobs):
            path, text, seconds, error = job.result()
            name = Path(path).relative_to(TOP).as_posix()
            if error is not None:
                failed.append(name)
                print(f"[execute] {name}: FAILED after {seconds:.1f} s\n{error}", flush=True)
                continue
            kept = EXECUTED / Path(path).relative_to(TOP)
            kept.parent.mkdir(parents=True, exist_ok=True)
            kept.write_text(text, encoding="utf-8")
            cache.cache_notebook_bundle(CacheBundleIn(nbformat.reads(text, as_version=4), uri[path],
                                                      data={"execution_seconds": seconds}),
                                        check_validity=False, overwrite=True)
            print(f"[execute] {name}: {seconds:.1f} s", flush=True)
    print(f"[execute] {len(paths)} notebooks on {args.jobs} workers in {time.perf_counter() - t0:.1f} s", flush=True)
    if failed:
        print(f"[execute] failed: {', '.join(failed)}", file=sys.stderr)
        return 1
    CONFIG.parent.mkdir(parents=True, exist_ok=True)
    CONFIG.write_text(yaml.safe_dump(build_config(config), sort_keys=False), encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
