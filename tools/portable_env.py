"""Print the environment of the portability pass (`make nbval-portable`), one NAME=VALUE a line.

The chapters' stored outputs must not depend on the floating-point path of the machine that re-executes them.
This pass re-executes them on a *different* path of the same machine, so that an output that prints round-off
fails here rather than on a reader's machine:

* numpy runs its baseline code only: every SIMD extension it would dispatch to at run time beyond its
  compile-time baseline (AVX2/AVX-512 kernels of sin, cos, exp, sums, ... on x86-64) is switched off with
  ``NPY_DISABLE_CPU_FEATURES``;
* OpenBLAS (numpy's and scipy's) uses an older core's kernels (``OPENBLAS_CORETYPE``: Nehalem on x86-64,
  ARMV8 on aarch64), so matrix products and solves sum in another order. Where the machine already sets
  ``OPENBLAS_CORETYPE`` (some processors need it for correct results) that setting is kept.

    make nbval-portable
    .venv/bin/python tools/portable_env.py                   # prints the settings
    .venv/bin/python tools/portable_env.py COMMAND ARGS...   # runs COMMAND with them
"""

from __future__ import annotations

import os
import platform
import sys

OLD_CORE = {"x86_64": "Nehalem", "amd64": "Nehalem", "aarch64": "ARMV8", "arm64": "ARMV8"}


def portable_env() -> dict[str, str]:
    from numpy._core._multiarray_umath import __cpu_dispatch__

    env = {}
    if __cpu_dispatch__:
        env["NPY_DISABLE_CPU_FEATURES"] = " ".join(__cpu_dispatch__)
    core = OLD_CORE.get(platform.machine().lower())
    if "OPENBLAS_CORETYPE" in os.environ:
        print(f"portable_env: keeping this machine's OPENBLAS_CORETYPE={os.environ['OPENBLAS_CORETYPE']}",
              file=sys.stderr)
    elif core:
        env["OPENBLAS_CORETYPE"] = core
    return env


def main(argv: list[str]) -> int:
    env = portable_env()
    for name, value in env.items():
        print(f"{name}={value}", file=sys.stderr if argv else sys.stdout)
    if not argv:
        return 0
    os.execvpe(argv[0], argv, {**os.environ, **env})


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
