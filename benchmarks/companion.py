"""The thesis's C++ free-fall programs timed here, in the same run as the matching ``pmdyn`` call (issue 17).

    THESIS_CPP_DIR=/path/to/SRSPM_dynamics .venv/bin/python benchmarks/run.py [--quick]
    THESIS_CPP_DIR=... .venv/bin/python benchmarks/companion.py [--quick]      (this section alone)

``THESIS_CPP_DIR`` is a work tree of the companion repository (github.com/akhilsathuluri/SRSPM_dynamics). It has
no licence, so nothing of it is copied into this repository: each program's sources are copied into a build
cache outside the repository (``$PMDYN_COMPANION_CACHE``, else ``~/.cache/pmdyn/companion``), keyed by a hash of
its sources and the compiler, and built there with its own Makefile (``make -j2 CXX=clang++``, ``g++`` when
clang++ is missing; Eigen's include directory through ``CPLUS_INCLUDE_PATH``). A cached build is reused.

Per program:

* the integration settings are read from its ``main`` (``gsl_odeiv2_driver_alloc_y_new(&sys,
  gsl_odeiv2_step_rkf45, hstart, epsabs, epsrel)``, the end time ``t1``, the number of outputs) and given to
  ``pmdyn.simulate`` as ``method="rkf45", h0=hstart, atol=epsabs, rtol=epsrel``, ``samples`` outputs;
* the program as committed (its output writes are commented out) runs as a whole process, the way the thesis
  timed it (``/usr/bin/time ./a``): wall time from spawn to exit. It alternates with the in-process user-facing
  call (``pmdyn.simulate(...)``, wall time of the whole call, output sampling included), N pairs, first run of
  each discarded; medians and the ratio pmdyn / C++ come from the same pairs;
* "same problem": a second build of the program (``check``) whose main has its own output block un-commented
  (``qxdata.dat``, written at 17 digits) and counts its right-hand-side calls, is run once; its trajectory is
  compared with pmdyn's at the outputs. The check build is also timed in the alternation (outputs written).

Every pmdyn side runs compiled: GSL's own rkf45 driver in C around the formulation's compiled right-hand side,
the outputs sampled in C (:mod:`pmdyn.simulation.compiled`). ``simulate`` has no option for the companion's
6-RSS coupler: that row calls the same driver on :class:`pmdyn.mechanisms.six_rss.specification.SixRSSTask`. Its C++ uses the companion's
coupler angular velocity (conventions, 6-RSS): the ratio is taken with ``coupler="companion"`` (the C++'s model,
compiled; the same problem), and the "consistent" coupler (``coupler="consistent"``, now named ``"slaved"``: placed and
turning with R_y R_x, its spin tied to the two angles; pmdyn's default is now ``"free"``, the spin free) is timed
beside it, as in the recorded results.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import re
import shutil
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

# the six programs: folder in the companion repository, the pmdyn formulation, what qxdata.dat holds
PROGRAMS = {
    "configuration": dict(folder="Configuration-space/CPP", formulation="configuration", published="configuration",
                          label="configuration space", columns="q = (phi, psi, l), 18"),
    "actuator": dict(folder="Actuator-space/CPP", formulation="actuator", published="actuator",
                     label="actuator space", columns="leg lengths l, 6"),
    "task": dict(folder="Task-space/CPP", formulation="task", published="task", label="task space",
                 columns="pose x, 6"),
    "ecs-actuator": dict(folder="Extended-configuration-space-to-actuator-space/CPP", formulation="ecs-actuator",
                         published="extended-actuator", label="ECS -> actuator space", columns="leg lengths l, 6"),
    "ecs-task": dict(folder="Extended-configuration-space-to-task-space/CPP", formulation="ecs-task",
                     published="extended-task", label="ECS -> task space", columns="pose x, 6"),
    "six-rss": dict(folder="6_RSS/CPP", formulation=None, published="six-rss", label="6-RSS, ECS -> task space",
                    columns="pose x, 6"),
}
# what the brief and the thesis say; the values used are those read from each main (a mismatch is recorded)
EXPECTED = {"configuration": (1e-6, 1.0), "actuator": (1e-7, 0.48), "task": (1e-7, 1.0),
            "ecs-actuator": (1e-7, 0.48), "ecs-task": (1e-6, 1.0), "six-rss": (1e-6, 0.7)}
PATCH_VERSION = "check-1"          # bump when the check build's edit changes
X0 = [0.0, 0.0, 1.1, 0.0, 0.0, 0.0]
HERE = Path(__file__).resolve().parent


# ---- the programs' settings, read from their mains --------------------------------------------------------------
def read_settings(main_src: str) -> dict:
    m = re.search(r"gsl_odeiv2_driver_alloc_y_new\s*\(\s*&sys\s*,\s*gsl_odeiv2_step_(\w+)\s*,\s*([^,]+),\s*([^,]+),"
                  r"\s*([^)]+)\)", main_src)
    if not m:
        raise ValueError("no gsl_odeiv2_driver_alloc_y_new call in the main")
    stepper, hstart, epsabs, epsrel = m.group(1), *(float(g) for g in m.groups()[1:])
    t1 = float(re.search(r"\bt1\s*=\s*([0-9.eE+-]+)", main_src).group(1))
    n = re.search(r"for\s*\(\s*i\s*=\s*1\s*;\s*i\s*<=\s*(\w+(?:\.\d*)?)\s*;", main_src).group(1)
    if not re.fullmatch(r"[0-9.]+", n):       # a named count (chops = 100.0)
        n = re.search(rf"\b{n}\s*=\s*([0-9.]+)", main_src).group(1)
    y0 = re.search(r"double\s+y\[(\d+)\]\s*=\s*\{([^}]*)\}", main_src)
    values = [float(v) for v in y0.group(2).replace("\n", " ").split(",") if v.strip()]
    return dict(stepper=stepper, hstart=hstart, epsabs=epsabs, epsrel=epsrel, t_end=t1, outputs=int(float(n)),
                dimension=int(y0.group(1)), y0=values)


def check_source(main_src: str) -> str:
    """The main with its own output block un-commented (qxdata.dat, dqxdata.dat, dddata.dat at 17 digits) and a
    counter of right-hand-side calls, GSL's step counts printed to stderr at the end. Built only in the cache."""
    def uncomment(src, marker):
        i = src.index(marker)
        a, b = src.rindex("/*", 0, i), src.index("*/", i)
        return src[:a] + src[a + 2:b] + src[b + 2:]
    src = uncomment(main_src, 'file.open("qxdata.dat")')
    src = uncomment(src, "file <<")
    src = src.replace('file.open("qxdata.dat");', 'file.open("qxdata.dat"); file.precision(17); '
                      'dfile.precision(17); ddfile.precision(17);', 1)
    src = re.sub(r"(int\s+func\s*\([^)]*\)\s*\{)", r"static long pmdyn_nfev = 0;\n\1 ++pmdyn_nfev;", src, count=1)
    src = src.replace("gsl_odeiv2_driver_free (d);",
                      'fprintf(stderr, "pmdyn-check nfev %ld steps %lu failed %lu\\n", pmdyn_nfev, '
                      '(unsigned long) d->e->count, (unsigned long) d->e->failed_steps);\n    '
                      "gsl_odeiv2_driver_free (d);", 1)
    return src


# ---- building -------------------------------------------------------------------------------------------------
def cxx():
    """(compiler, version line): clang++ as the Makefiles ask, else g++."""
    for cand in ("clang++", "g++"):
        path = shutil.which(cand)
        if path:
            ver = subprocess.run([path, "--version"], capture_output=True, text=True).stdout.splitlines()[0]
            return cand, ver
    return None, None


def eigen_include():
    try:
        out = subprocess.run(["pkg-config", "--cflags-only-I", "eigen3"], capture_output=True, text=True)
        if out.returncode == 0 and out.stdout.strip():
            return out.stdout.split()[0][2:]
    except FileNotFoundError:
        pass
    for cand in ("/usr/include/eigen3", "/usr/local/include/eigen3"):
        if Path(cand, "Eigen", "Dense").is_file():
            return cand
    return None


def _sources(folder: Path):
    return sorted(p for p in folder.rglob("*") if p.is_file() and (p.suffix in (".cpp", ".h") or p.name == "Makefile"))


def cache_root() -> Path:
    env = os.environ.get("PMDYN_COMPANION_CACHE")
    if env:
        return Path(env)
    return Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "pmdyn" / "companion"


def makefile_flags(makefile: Path) -> str:
    """The Makefile's CXXFLAGS value without its trailing comment (part of the object-cache key)."""
    m = re.search(r"^CXXFLAGS\s*=\s*([^#\n]*)", makefile.read_text(), re.M)
    return " ".join(m.group(1).split()) if m else ""


def _object_key(cpp: Path, version: str, flags: str) -> str:
    return hashlib.sha256(cpp.read_bytes() + f"|{version}|{flags}".encode()).hexdigest()


def _generated_sources(tree: Path):
    """The generated matrix-element files (everything but the main): they include only system headers, and the
    configuration-, actuator- and task-space programs share them byte for byte (324 files of Cmat/)."""
    return [p for p in tree.rglob("*.cpp") if p.parent != tree]


def reuse_objects(tree: Path, version: str, flags: str) -> int:
    """Copy the cached objects of identical generated sources into the tree (newer than their sources, so make
    keeps them): the same source, compiler and flags give the same object."""
    store, n = cache_root() / "objects", 0
    for cpp in _generated_sources(tree):
        obj = store / (_object_key(cpp, version, flags) + ".o")
        if obj.is_file():
            shutil.copyfile(obj, cpp.with_suffix(".o"))
            n += 1
    return n


def store_objects(tree: Path, version: str, flags: str) -> None:
    store = cache_root() / "objects"
    store.mkdir(parents=True, exist_ok=True)
    for cpp in _generated_sources(tree):
        obj = cpp.with_suffix(".o")
        dst = store / (_object_key(cpp, version, flags) + ".o")
        if obj.is_file() and not dst.is_file():
            tmp = dst.with_suffix(".tmp")
            shutil.copyfile(obj, tmp)
            tmp.replace(dst)


def build(root: Path, key: str, log=print) -> dict:
    """Build the program `key` (and its check variant) in the cache; returns paths and build facts."""
    spec = PROGRAMS[key]
    folder = root / spec["folder"]
    compiler, version = cxx()
    if compiler is None:
        raise RuntimeError("no C++ compiler (clang++ or g++)")
    srcs = _sources(folder)
    h = hashlib.sha256()
    for p in srcs:
        h.update(str(p.relative_to(folder)).encode() + b"\0" + p.read_bytes() + b"\0")
    h.update(f"{version}|{PATCH_VERSION}".encode())
    digest = h.hexdigest()[:16]
    out = cache_root() / f"{key}-{digest}"
    env = dict(os.environ)
    inc = eigen_include()
    if inc:
        env["CPLUS_INCLUDE_PATH"] = inc + (":" + env["CPLUS_INCLUDE_PATH"] if env.get("CPLUS_INCLUDE_PATH") else "")
    # the record names places by their role, not by this machine's paths (it is committed)
    info = dict(compiler=compiler, compiler_version=version, source_hash=digest,
                build_dir=f"<companion cache>/{out.name}",
                n_sources=sum(p.suffix == ".cpp" for p in srcs), cached=True, build_s=0.0)
    timed, check = out / "timed", out / "check"
    if not (timed / "a").is_file() or not (check / "a").is_file():
        info["cached"] = False
        t0 = time.perf_counter()
        out.mkdir(parents=True, exist_ok=True)
        shutil.rmtree(timed, ignore_errors=True)
        shutil.rmtree(check, ignore_errors=True)
        for p in srcs:
            dst = timed / p.relative_to(folder)
            dst.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(p, dst)
        flags = makefile_flags(timed / "Makefile")
        info["objects_reused"] = reuse_objects(timed, version, flags)
        log(f"companion: building {spec['folder']} ({info['n_sources']} .cpp, {info['objects_reused']} objects "
            f"reused) with {compiler} in {out}")
        res = subprocess.run(["make", "-j2", f"CXX={compiler}"], cwd=timed, env=env, capture_output=True, text=True)
        if res.returncode != 0 or not (timed / "a").is_file():
            raise RuntimeError(f"building {spec['folder']} failed:\n{res.stderr[-3000:]}")
        store_objects(timed, version, flags)
        # the check build: the same objects (mtimes kept) and a new main, so make recompiles the main only
        shutil.copytree(timed, check, copy_function=shutil.copy2)
        (check / "a").unlink()
        (check / "dynamics_main.o").unlink(missing_ok=True)
        (check / "dynamics_main.cpp").write_text(check_source((timed / "dynamics_main.cpp").read_text()))
        res = subprocess.run(["make", "-j2", f"CXX={compiler}"], cwd=check, env=env, capture_output=True, text=True)
        if res.returncode != 0 or not (check / "a").is_file():
            raise RuntimeError(f"building the check variant of {spec['folder']} failed:\n{res.stderr[-3000:]}")
        info["build_s"] = time.perf_counter() - t0
        (out / "build.json").write_text(json.dumps(info, indent=2))
    elif (out / "build.json").is_file():
        info["first_build_s"] = json.loads((out / "build.json").read_text()).get("build_s")
    info["settings"] = read_settings((folder / "dynamics_main.cpp").read_text())
    info["timed"], info["check"] = str(timed / "a"), str(check / "a")
    return info


# ---- running --------------------------------------------------------------------------------------------------
def run_process(exe: str, cwd: str) -> float:
    """Wall time (s) of one whole run of the program, spawn to exit."""
    t0 = time.perf_counter()
    res = subprocess.run([exe], cwd=cwd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    dt = time.perf_counter() - t0
    if res.returncode != 0:
        raise RuntimeError(f"{exe} exited with {res.returncode}: {res.stderr.decode()[-500:]}")
    return dt


def spawn_overhead(repeats=21) -> float:
    """Median wall time of spawning /bin/true the same way (context: part of every C++ time)."""
    true = shutil.which("true") or "/bin/true"
    samples = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        subprocess.run([true], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        samples.append(time.perf_counter() - t0)
    return statistics.median(samples)


def pmdyn_call(key: str, s: dict):
    """The in-process call on the program's problem: () -> (trajectory-like, status)."""
    import pmdyn
    import pmdyn.errors

    kw = dict(t_end=s["t_end"], samples=s["outputs"], method="rkf45", rtol=s["epsrel"], atol=s["epsabs"],
              h0=s["hstart"])
    form_name = PROGRAMS[key]["formulation"]
    if form_name is not None:
        xdot0 = None
        if key == "configuration":
            xdot0 = configuration_rates(s)

        def call():
            try:
                return pmdyn.simulate(X0, xdot0, formulation=form_name, **kw)
            except pmdyn.errors.SimulationError as exc:
                return exc.partial
        return call

    from pmdyn.mechanisms.six_rss.specification import SixRSSTask
    from pmdyn.simulation import compiled
    from pmdyn.simulation.integrators import integrate
    from pmdyn.simulation.simulate import Trajectory, sample_outputs

    def call(coupler="companion", fast=True):
        # what simulate does for an SRSPM formulation, on the 6-RSS (simulate has no option for the companion's
        # coupler): GSL's driver in C with the outputs generated in C where available, else the Python rkf45
        form = SixRSSTask(compiled=fast, coupler=coupler)
        x0 = np.asarray(X0)
        y0 = form.initial_state(x0)
        t_eval = np.linspace(0.0, s["t_end"], s["outputs"] + 1)
        t0 = time.perf_counter()
        if fast and compiled.available(form):
            sol, out = compiled.integrate(form, y0, t_eval, rtol=s["epsrel"], atol=s["epsabs"], h0=s["hstart"])
            seconds = time.perf_counter() - t0
            pose, legs, energy = out[:, :6], out[:, 6:12], out[:, 12]
            return Trajectory(sol.t, pose, legs, energy, sol.y, "six-rss-task", "rkf45", "ok", sol.message,
                              sol.nfev, sol.nsteps, sol.nrejected, seconds)
        sol = integrate(form.rhs, (0.0, s["t_end"]), y0, method="rkf45", t_eval=t_eval, rtol=s["epsrel"],
                        atol=s["epsabs"], h0=s["hstart"])
        seconds = time.perf_counter() - t0
        _, pose, legs, energy, _ = sample_outputs(form, sol.t, sol.y, x0)
        return Trajectory(sol.t, pose, legs, energy, sol.y, "six-rss-task", "rkf45", "ok", sol.message, sol.nfev,
                          sol.nsteps, sol.nrejected, seconds)
    return call


def configuration_rates(s):
    """The task-space rates whose leg rates are the configuration program's initial ones (leg 1 at 0.1 m/s)."""
    from pmdyn.mechanisms.srspm.kinematics import leg_jacobian
    from pmdyn.mechanisms.srspm.parameters import SRSPMParameters

    ldot = np.asarray(s["y0"][18 + 12:18 + 18])
    return np.linalg.solve(leg_jacobian(SRSPMParameters.thesis(), np.asarray(X0)), ldot)


def same_problem(key: str, info: dict, call, s: dict) -> dict:
    """Run the check build once in its folder, compare its qxdata.dat with pmdyn's trajectory at the outputs."""
    cwd = str(Path(info["check"]).parent)
    for name in ("qxdata.dat", "dqxdata.dat", "dddata.dat"):
        Path(cwd, name).unlink(missing_ok=True)
    res = subprocess.run([info["check"]], cwd=cwd, capture_output=True, text=True)
    m = re.search(r"pmdyn-check nfev (\d+) steps (\d+) failed (\d+)", res.stderr)
    cpp = np.loadtxt(Path(cwd, "qxdata.dat"), ndmin=2)
    stdout = res.stdout.strip()
    traj = call()
    n = cpp.shape[1] - 1
    ours = traj.state[1:, :n]               # pmdyn's row 0 is t = 0, the C++ writes from the first output on
    k = min(len(ours), len(cpp))
    out = dict(cpp_outputs=int(len(cpp)), pmdyn_outputs=int(len(traj.t) - 1), compared_outputs=int(k),
               compared=PROGRAMS[key]["columns"], t_max_diff=float(np.abs(cpp[:k, 0] - traj.t[1:k + 1]).max()),
               max_abs_diff=float(np.abs(cpp[:k, 1:] - ours[:k]).max()),
               max_abs_diff_first_output=float(np.abs(cpp[0, 1:] - ours[0]).max()),
               cpp_rhs_calls=int(m.group(1)) if m else None,
               cpp_steps=int(m.group(2)) - int(m.group(3)) if m else None,   # GSL's count includes the failed
               cpp_failed_steps=int(m.group(3)) if m else None, cpp_stdout=stdout[-300:] or None,
               initial_state_max_diff=float(np.abs(traj.state[0] - np.asarray(s["y0"])).max())
               if len(s["y0"]) == traj.state.shape[1] else None,
               pmdyn_rhs_calls=int(traj.nfev), pmdyn_steps=int(traj.nsteps), pmdyn_rejected=int(traj.nrejected),
               pmdyn_status=traj.status, pmdyn_message=traj.message[:300] if traj.status != "ok" else "")
    if key == "six-rss":   # the consistent (slaved-spin) coupler angular velocity, as recorded
        alt = call(coupler="consistent")
        out["max_abs_diff_consistent_coupler"] = float(np.abs(cpp[:k, 1:] - alt.state[1:k + 1, :n]).max())
        out["pmdyn_rhs_calls_consistent_coupler"] = int(alt.nfev)
    if key in ("actuator", "ecs-actuator"):
        # the actuator maps stop at the singular pose: compare up to the last output both reached
        out["note"] = "compared up to the last output both reached"
    return out


def time_pairs(info: dict, call, pairs: int, extra=None) -> dict:
    """Alternate: C++ as committed, pmdyn call, C++ check build (outputs written) [, an extra pmdyn call];
    first round discarded."""
    timed_cwd, check_cwd = str(Path(info["timed"]).parent), str(Path(info["check"]).parent)
    cpp, ours, cpp_out, more = [], [], [], []
    for r in range(pairs + 1):
        a = run_process(info["timed"], timed_cwd)
        t0 = time.perf_counter()
        call()
        b = time.perf_counter() - t0
        c = run_process(info["check"], check_cwd)
        if extra is not None:
            t0 = time.perf_counter()
            extra()
            more.append(time.perf_counter() - t0)
        if r:
            cpp.append(a); ours.append(b); cpp_out.append(c)
    ratios = [b / a for a, b in zip(cpp, ours)]
    res = {}
    if extra is not None:
        res = dict(pmdyn_extra_ms=statistics.median(more[1:]) * 1e3,
                   ratio_extra=statistics.median(more[1:]) / statistics.median(cpp))
    return res | dict(pairs=pairs, cpp_ms=statistics.median(cpp) * 1e3, pmdyn_ms=statistics.median(ours) * 1e3,
                ratio=statistics.median(ours) / statistics.median(cpp), ratio_median_of_pairs=statistics.median(ratios),
                cpp_with_outputs_ms=statistics.median(cpp_out) * 1e3,
                ratio_to_cpp_with_outputs=statistics.median(ours) / statistics.median(cpp_out),
                cpp_samples_ms=[x * 1e3 for x in cpp], pmdyn_samples_ms=[x * 1e3 for x in ours],
                cpp_with_outputs_samples_ms=[x * 1e3 for x in cpp_out])


# ---- the right-hand-side limit (ECS -> task) ------------------------------------------------------------------
_DRIVER_C = r"""
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
typedef int (*rhs_t)(const double *, double *, double *);
static double now(void) { struct timespec ts; clock_gettime(CLOCK_MONOTONIC, &ts); return ts.tv_sec + 1e-9 * ts.tv_nsec; }
int main(int argc, char **argv)
{
    /* argv: library, symbol, data file (nctx, ctx, nstates, states of size 2*nx), nx, calls, repeats */
    void *lib = dlopen(argv[1], RTLD_NOW);
    if (!lib) { fprintf(stderr, "%s\n", dlerror()); return 2; }
    rhs_t f = (rhs_t) dlsym(lib, argv[2]);
    if (!f) { fprintf(stderr, "%s\n", dlerror()); return 2; }
    FILE *fh = fopen(argv[3], "rb");
    int nx = atoi(argv[4]); long calls = atol(argv[5]); int repeats = atoi(argv[6]);
    double nctx_d, ns_d;
    if (fread(&nctx_d, sizeof(double), 1, fh) != 1) return 3;
    int nctx = (int) nctx_d;
    double *ctx = malloc(nctx * sizeof(double));
    if (fread(ctx, sizeof(double), nctx, fh) != (size_t) nctx) return 3;
    if (fread(&ns_d, sizeof(double), 1, fh) != 1) return 3;
    int ns = (int) ns_d;
    double *ys = malloc((size_t) ns * 2 * nx * sizeof(double)), out[64], sink = 0.0;
    if (fread(ys, sizeof(double), (size_t) ns * 2 * nx, fh) != (size_t) ns * 2 * nx) return 3;
    fclose(fh);
    for (int r = 0; r < repeats; r++) {
        double t0 = now();
        int bad = 0;
        for (long k = 0; k < calls; k++) {
            bad |= f(ys + (k % ns) * 2 * nx, out, ctx);
            sink += out[nx];
        }
        printf("%.6e %d\n", (now() - t0) / calls, bad);
    }
    fprintf(stderr, "sink %g\n", sink);
    return 0;
}
"""


def rhs_limit(quick: bool, simulate_ms: float | None = None) -> dict:
    """ECS -> task free fall: the compiled right-hand side's time per call measured in a C loop (dlopen of the
    cached reduced kernel, the trajectory's own states in turn), times the call count of the run."""
    import pmdyn
    from pmdyn.codegen.kernel import compiler
    from pmdyn.mechanisms.srspm.specification import ExtendedTask

    cc = compiler()
    form = ExtendedTask()
    if cc is None or form.reduced is None:
        return dict(skipped="no C compiler: the compiled right-hand side is not built")
    fk = form.reduced
    traj = pmdyn.simulate(X0, formulation="ecs-task", t_end=1.0, samples=100, method="rkf45", rtol=0.0, atol=1e-6,
                          h0=1e-6)
    nx = fk.nx
    with tempfile.TemporaryDirectory() as tmp:
        src, exe, data = Path(tmp, "loop.c"), Path(tmp, "loop"), Path(tmp, "data.bin")
        src.write_text(_DRIVER_C)
        res = subprocess.run([cc, "-O2", "-o", str(exe), str(src), "-ldl"], capture_output=True, text=True)
        if res.returncode != 0:
            return dict(skipped=f"the C loop did not compile: {res.stderr[-300:]}")
        states = np.asarray(traj.state, dtype=float)
        blob = np.concatenate([[len(fk.ctx)], fk.ctx, [len(states)], states.ravel()])
        blob.astype("<f8").tofile(data)
        calls = 20000 if quick else 200000
        res = subprocess.run([str(exe), str(fk.entry / "reduced.so"), fk.meta["func"] + "_rhs_ctx", str(data),
                              str(nx), str(calls), "7"], capture_output=True, text=True)
        if res.returncode != 0:
            return dict(skipped=f"the C loop failed: {res.stderr[-300:]}")
        rows = [line.split() for line in res.stdout.split("\n") if line.strip()]
        per_call = statistics.median(float(r[0]) for r in rows)
        codes = {int(r[1]) for r in rows}
    # the same kernel through ctypes from Python (pmdyn's rhs: copy in, foreign call, copy out)
    y = traj.state[50]
    inner = 2000 if quick else 20000
    samples = []
    for _ in range(7):
        t0 = time.perf_counter()
        for _ in range(inner):
            form.rhs(0.0, y)
        samples.append((time.perf_counter() - t0) / inner)
    py_call = statistics.median(samples)
    limit_ms = traj.nfev * per_call * 1e3
    out = dict(method="nfev x per-call time of the cached reduced kernel (reduced.so, its *_rhs_ctx entry) "
                      "called from a C loop (dlopen, -O2 driver), cycling through the run's 101 output states; "
                      "median of 7 loops of %d calls" % calls,
               rhs_calls=int(traj.nfev), steps=int(traj.nsteps), kernel_us_c_loop=per_call * 1e6,
               kernel_return_codes=sorted(codes), rhs_us_python=py_call * 1e6, rhs_limit_ms=limit_ms,
               rhs_python_ms=traj.nfev * py_call * 1e3, integrate_ms=traj.seconds * 1e3)
    if simulate_ms is not None:
        out["simulate_ms"] = simulate_ms
        out["rhs_share_of_simulate"] = limit_ms / simulate_ms
    return out


# ---- the section ----------------------------------------------------------------------------------------------
def companion_section(quick: bool = False, log=print, rhs: dict | None = None) -> dict:
    """The `companion` section of results.json, or {"skipped": why}. ``rhs``: :func:`rhs_limit` measured earlier in
    the run (run.py measures it while the kernel cache of the run still exists); else measured here."""
    root = os.environ.get("THESIS_CPP_DIR")
    if not root:
        return dict(skipped="THESIS_CPP_DIR is not set: the thesis's C++ programs were not built or timed, "
                            "so no ratio to them is reported")
    root = Path(root)
    if not root.is_dir():
        return dict(skipped=f"THESIS_CPP_DIR={root} is not a directory")
    from pmdyn.data import companion_timings

    pairs = 3 if quick else 10
    rows, failures = {}, {}
    overhead = spawn_overhead()
    for key, spec in PROGRAMS.items():
        try:
            info = build(root, key, log)
        except Exception as exc:                      # a missing folder, no GSL, a compile error: record why
            failures[key] = str(exc)[-1000:]
            log(f"companion: {key} skipped: {str(exc)[:200]}")
            continue
        s = info["settings"]
        expected = EXPECTED[key]
        mismatch = [f"hstart {s['hstart']:g} (expected {expected[0]:g})"] if s["hstart"] != expected[0] else []
        if s["t_end"] != expected[1]:
            mismatch.append(f"t_end {s['t_end']:g} (expected {expected[1]:g})")
        call = pmdyn_call(key, s)
        call()                                        # load the kernels once (not timed)
        log(f"companion: {key}: checking the trajectory, then {pairs} alternating pairs")
        check = same_problem(key, info, call, s)
        extra = (lambda: call(coupler="consistent")) if key == "six-rss" else None
        timing = time_pairs(info, call, pairs, extra)
        if extra is not None:
            timing["pmdyn_consistent_coupler_ms"] = timing.pop("pmdyn_extra_ms")
            timing["ratio_consistent_coupler"] = timing.pop("ratio_extra")
        settings = dict(method="rkf45 (GSL semantics)", h0=s["hstart"], atol=s["epsabs"], rtol=s["epsrel"],
                        t_end=s["t_end"], outputs=s["outputs"], x0=X0, state_dimension_cpp=s["dimension"])
        if key == "configuration":
            settings["xdot0"] = configuration_rates(s).tolist()
            settings["initial_leg_rates"] = s["y0"][30:36]
        if key == "six-rss":
            settings["payload_kg"] = 200.0
            settings["not_expressible"] = ("pmdyn.simulate has no 6-RSS formulation: integrate(SixRSSTask(...).rhs, "
                                           "method='rkf45', same settings) with simulate's output sampling; "
                                           "timed with the companion's coupler angular velocity (the C++'s model, "
                                           "compiled), pmdyn's consistent coupler timed beside it")
        rows[key] = dict(label=spec["label"], folder=spec["folder"], **timing, settings=settings,
                         settings_mismatch=mismatch, same_problem=check,
                         build={k: info[k] for k in ("compiler", "compiler_version", "source_hash", "build_dir",
                                                     "n_sources", "cached", "build_s", "objects_reused")
                                if k in info},
                         companion_published_mean_ms=float(companion_timings(spec["published"]).mean()) * 1e3)
        log(f"companion: {key}: C++ {timing['cpp_ms']:.1f} ms, pmdyn {timing['pmdyn_ms']:.1f} ms, "
            f"ratio {timing['ratio']:.3f}, max |diff| {check['max_abs_diff']:.1e}")
    ecs = rows.get("ecs-task")
    limit = dict(rhs if rhs is not None else rhs_limit(quick, None))
    if ecs and "rhs_limit_ms" in limit:
        limit["simulate_ms"] = ecs["pmdyn_ms"]
        limit["rhs_share_of_simulate"] = limit["rhs_limit_ms"] / ecs["pmdyn_ms"]
        limit["cpp_ms"] = ecs["cpp_ms"]
        limit["limit_ratio_to_cpp"] = limit["rhs_limit_ms"] / ecs["cpp_ms"]
    return dict(thesis_cpp_dir="$THESIS_CPP_DIR", pairs=pairs, spawn_overhead_ms=overhead * 1e3,
                timing="wall time: each C++ program as a whole process (spawn to exit, as the thesis's /usr/bin/time), "
                       "pmdyn the whole in-process call; alternating, first round discarded; medians",
                programs=rows, failed=failures, rhs_limit_ecs_task=limit)


def print_table(sec: dict, print=print):
    if "skipped" in sec:
        print(f"\ncompanion comparison skipped: {sec['skipped']}")
        return
    print(f"\nThesis's C++ programs timed in this run ({sec['pairs']} alternating pairs, medians; "
          f"process spawn alone {sec['spawn_overhead_ms']:.2f} ms), cf. Table 6.2")
    print(f"{'program':26s} {'C++ ms':>8s} {'C++ +out':>8s} {'pmdyn ms':>9s} {'ratio':>7s} {'rhs C++':>8s} "
          f"{'rhs pmdyn':>9s} {'max |diff|':>10s}  {'published ms (context)':>22s}")
    for key, r in sec["programs"].items():
        c = r["same_problem"]
        print(f"{r['label']:26s} {r['cpp_ms']:8.2f} {r['cpp_with_outputs_ms']:8.2f} {r['pmdyn_ms']:9.2f} "
              f"{r['ratio']:7.3f} {c['cpp_rhs_calls'] or 0:8d} {c['pmdyn_rhs_calls']:9d} {c['max_abs_diff']:10.1e}  "
              f"{r['companion_published_mean_ms']:22.1f}")
    for key, why in sec.get("failed", {}).items():
        print(f"{PROGRAMS[key]['label']:26s} not timed: {why[:150]}")
    six = sec["programs"].get("six-rss")
    if six and "pmdyn_consistent_coupler_ms" in six:
        print(f"6-RSS: timed with the C++'s (companion) coupler model; pmdyn's consistent coupler "
              f"{six['pmdyn_consistent_coupler_ms']:.2f} ms (ratio {six['ratio_consistent_coupler']:.3f}), max |diff| "
              f"to the C++ {six['same_problem']['max_abs_diff_consistent_coupler']:.1e} m (a different model)")
    print("C++ +out: the check build, its own output block un-commented (qxdata.dat etc. written); rhs: right-hand "
          "sides of the run; max |diff|: C++ qxdata.dat vs pmdyn's state at the outputs")
    lim = sec.get("rhs_limit_ecs_task", {})
    if "rhs_limit_ms" in lim:
        print(f"ECS -> task limit: {lim['rhs_calls']} right-hand sides x {lim['kernel_us_c_loop']:.2f} us (C loop) "
              f"= {lim['rhs_limit_ms']:.3f} ms vs the whole simulate call {lim.get('simulate_ms', float('nan')):.2f} ms"
              f" (through ctypes {lim['rhs_us_python']:.2f} us per call)")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--into", help="a results.json (benchmarks/run.py's) whose companion section is replaced by this "
                                   "run's, with the machine named, for benchmarks/targets.py")
    args = ap.parse_args(argv)
    sec = companion_section(args.quick)
    print_table(sec)
    if args.into:
        import platform
        import sys

        path = Path(args.into)
        results = json.loads(path.read_text()) if path.is_file() else {}
        if "skipped" not in sec:
            sec["machine"] = dict(python=sys.version.split()[0], platform=platform.platform(),
                                  processor=platform.processor(), cpus=os.cpu_count(), numpy=np.__version__)
        sec["measured_alone"] = "benchmarks/companion.py --into: this section's run, the others' from run.py's"
        results["companion"] = sec
        path.write_text(json.dumps(results, indent=2))
        print(f"wrote the companion section into {path}")


if __name__ == "__main__":
    main()
