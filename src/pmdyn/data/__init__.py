"""Published outputs of the thesis's companion programs, shipped with the package.

The files in ``pmdyn/data/companion/`` are copies of outputs that the companion repository
``akhilsathuluri/SRSPM_dynamics`` (A. Sathuluri) publishes at commit
``d20e6388c71dd73514fcf78b3d9ab7badc0aaecd``; ``companion/README.md`` names each file's path there, its git blob
hash and its columns. They are *that program's* results (generated C++ integrated by GSL's rkf45 driver, timed by
GNU ``time``), never ours: the book and the tests compare with them.

* :func:`companion_freefall` -- the task-space C++ program's free fall (pose and rates at 100 outputs over 1 s)
* :func:`companion_timings`  -- the 1000 wall times of one C++ program (s), by :data:`TIMED_PROGRAMS` key
* :func:`companion_file`     -- the path of one shipped file

Examples
--------
>>> from pmdyn.data import companion_freefall, companion_timings
>>> ff = companion_freefall()
>>> ff.t.shape, ff.pose.shape, ff.rates.shape
((100,), (100, 6), (100, 6))
>>> round(float(companion_timings("extended-task").mean()), 4)
0.0416
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

#: The companion repository and the commit the files were copied from.
SOURCE_REPOSITORY = "akhilsathuluri/SRSPM_dynamics"
SOURCE_COMMIT = "d20e6388c71dd73514fcf78b3d9ab7badc0aaecd"

#: The platform's mass (kg) and principal inertias about its centre (kg m^2) hard-coded in the companion code
#: ("from the CAD model"): there is no formula for them, so they are the only typed-in mechanical numbers. The
#: SRSPM's parameters and the 6-RSS's (which carries the same platform) both read them from here.
CAD_PLATFORM_MASS = 0.20339
CAD_PLATFORM_INERTIA = (1.17172, 1.17172, 2.343101)

#: Key -> (shipped file, the program it times, in the thesis's words). Each file holds 1000 wall times (s) of the
#: whole process, GNU ``time -f %e`` (10 ms resolution), run by the companion's own timing scripts.
TIMED_PROGRAMS = {
    "configuration": ("config_exectime.csv", "configuration space"),
    "actuator": ("act_exectime.csv", "actuator space"),
    "task": ("task_exectime.csv", "task space"),
    "extended-actuator": ("extended_act_exectime.csv", "extended configuration space -> actuator space"),
    "extended-task": ("extended_task_exectime.csv", "extended configuration space -> task space"),
    "six-rss": ("6rss_exectime.csv", "6-RSS, extended configuration space -> task space"),
    # The ECS -> actuator program timed twice more, with the passive Jacobian inverted explicitly and solved by LU
    # (the thesis's Sec. 6.1.2 point); same format.
    "extended-actuator-inverse": ("Jmatinverse.csv", "ECS -> actuator space, explicit inverse of J"),
    "extended-actuator-linsolve": ("linsolvedd.csv", "ECS -> actuator space, LU solve"),
}


def companion_file(name: str) -> Path:
    """The path of a shipped companion file, e.g. ``companion_file("task-space-freefall-q.dat")``."""
    path = Path(__file__).parent / "companion" / name      # (beside this module: no importlib.resources)
    if not path.is_file():
        known = sorted(p.name for p in path.parent.iterdir() if p.suffix in (".csv", ".dat"))
        raise FileNotFoundError(f"no companion file {name!r} in {path.parent}; shipped: {', '.join(known)}")
    return path


@dataclass(frozen=True)
class CompanionFreeFall:
    """The task-space C++ program's free fall from x = (0, 0, 1.1 m, 0, 0, 0) at rest.

    GSL rkf45 driver, hstart 1e-7, epsabs 1e-6, epsrel 0, 100 outputs over 1 s, printed with 6 significant digits.
    ``t`` (s, 0.01 ... 1.0), ``pose`` rows (x, y, z in m; c1, c2, c3 Cayley/Gibbs parameters), ``rates`` rows
    (xdot, ydot, zdot in m/s; c1dot, c2dot, c3dot in 1/s).
    """

    t: np.ndarray
    pose: np.ndarray
    rates: np.ndarray


def companion_freefall() -> CompanionFreeFall:
    """The companion's task-space free fall (see :class:`CompanionFreeFall`)."""
    q = np.loadtxt(companion_file("task-space-freefall-q.dat"))
    qdot = np.loadtxt(companion_file("task-space-freefall-qdot.dat"))
    if q.shape != (100, 7) or qdot.shape != (100, 7) or not np.array_equal(q[:, 0], qdot[:, 0]):
        raise ValueError(f"companion free-fall files are damaged: shapes {q.shape}, {qdot.shape}")
    return CompanionFreeFall(t=q[:, 0], pose=q[:, 1:], rates=qdot[:, 1:])


def companion_timings(program: str) -> np.ndarray:
    """The 1000 whole-process wall times (s) of one companion program; ``program`` is a :data:`TIMED_PROGRAMS` key."""
    if program not in TIMED_PROGRAMS:
        raise KeyError(f"unknown companion program {program!r}; known: {', '.join(TIMED_PROGRAMS)}")
    times = np.loadtxt(companion_file(TIMED_PROGRAMS[program][0]))
    if times.shape != (1000,):
        raise ValueError(f"{TIMED_PROGRAMS[program][0]} should hold 1000 times, has shape {times.shape}")
    return times
