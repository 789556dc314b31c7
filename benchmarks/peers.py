"""Peer benchmark: Pinocchio's and MuJoCo's closed-loop dynamics of the SRSPM against pmdyn (issue 8, item 2).

    .venv/bin/python benchmarks/peers.py [--quick]

Prints and writes benchmarks/peers.json:

* per-call time of one ``pin.constraintDynamics`` (24 dof, six CONTACT_3D loops) against one right-hand side
  of pmdyn's ECS -> task formulation (median of repeats, same state);
* the 1 s free fall from x0 = (0, 0, 1.1, 0, 0, 0) at equal accuracy: pmdyn (RKF45, thesis settings
  rtol = atol = 1e-6, and the loosest RKF45 tolerance reaching 1e-7) against Pinocchio (fixed-step RK4 with
  the largest step reaching the same pose deviation), each with its pose deviation from pmdyn's DOP853
  1e-12 reference and its loop-closure violation;
* MuJoCo (pmdyn.mechanisms.srspm.mujoco: soft equality loops, RK4, Newton solver): the time of one ``mj_step``
  (four forward evaluations) and of one ``mj_forward``, the 1 s free fall at dt = 2e-4, 1e-4, 5e-5 (stepping
  loop only, and the whole call with its outputs) with its pose deviation and loop-closure violation, and the
  equal-accuracy ratio "pmdyn 1 s run time / MuJoCo 1 s run time", pmdyn at the loosest RKF45 tolerance
  whose deviation is <= MuJoCo's (pmdyn's integration only against MuJoCo's stepping loop; also whole calls).
  MuJoCo's error is the soft constraints' compliance, O(dt^2), so the step buys accuracy at 1/dt cost.

Needs the peers extra (pip install -e '.[peers]'); without MuJoCo its rows are left out (with a note).
Timings are reported, never asserted.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from run import median_time  # noqa: E402  (one timing helper for both benchmark scripts)

HERE = Path(__file__).resolve().parent
X0 = np.array([0.0, 0.0, 1.1, 0.0, 0.0, 0.0])
RK4_STEPS = (1e-2, 5e-3, 2.5e-3, 2e-3, 1.25e-3, 1e-3, 5e-4, 2.5e-4)  # each divides the 10 ms output interval
RKF45_TOLS = (1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-11)
MUJOCO_STEPS = (2e-4, 1e-4, 5e-5)  # s; each divides the 10 ms output interval


def print_rk4_rows(engine, rows, timing):
    """One line per fixed-step RK4 run of a peer engine: its failure, or ``timing(row)`` then the accuracy."""
    for r in rows:
        if "failed" in r:
            print(f"  {engine} rk4 dt={r['dt']:.1e}: failed ({r['failed'][:60]})")
        else:
            print(f"  {engine} rk4 dt={r['dt']:.1e}: {timing(r)}"
                  f"dev {r['pose_deviation']:.1e}, loop {r['loop_position']:.1e} / {r['loop_velocity']:.1e}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats")
    ap.add_argument("--out", default=str(HERE / "peers.json"))
    args = ap.parse_args(argv)
    repeats = 3 if args.quick else 7

    try:
        import pinocchio as pin
    except ImportError as exc:
        print(f"peers skipped: Pinocchio is not installed ({exc}); run `make peers` first")
        return None

    import pmdyn
    from pmdyn.errors import SimulationError
    from pmdyn.mechanisms.srspm import mujoco as ms
    from pmdyn.mechanisms.srspm import pinocchio as ps
    from pmdyn.simulation import make_formulation

    peer = ps.build()
    form = make_formulation("ecs-task")

    # --- per call -------------------------------------------------------------------------------------
    x = X0 + np.array([0.02, -0.03, 0.05, 0.03, -0.02, 0.05])
    xd = np.array([0.1, -0.2, 0.3, 0.2, 0.1, -0.3])
    q, v = ps.to_pinocchio(peer, x, xd)
    y = np.concatenate([x, xd])
    tau = np.zeros(peer.model.nv)
    m, d, cm, cd, prox = peer.model, peer.data, peer.cmodels, peer.cdatas, peer.prox
    t_pin = median_time(lambda: pin.constraintDynamics(m, d, q, v, tau, cm, cd, prox), repeats, 2000)
    t_rhs = median_time(lambda: form.rhs_unchecked(0.0, y), repeats, 500)
    xdd_pin = ps.task_acceleration(peer, q, v, pin.constraintDynamics(m, d, q, v, tau, cm, cd, prox))
    xdd = form.accelerations(0.0, y)[0]
    agree = float(np.max(np.abs(xdd_pin - xdd)) / np.max(np.abs(xdd)))

    # --- reference --------------------------------------------------------------------------------------
    ref = pmdyn.simulate(X0, formulation="ecs-task", method="dop853", rtol=1e-12, atol=1e-12, t_end=1.0,
                         samples=100)
    R = ref.pose

    # --- MuJoCo runs ------------------------------------------------------------------------------------
    mj = None
    mj_rows = []
    if ms.available():
        mjs = ms.build(dt=1e-4)
        ms.set_state(mjs, x, xd)
        mjm, mjd = mjs.model, mjs.data
        step_state = (mjd.qpos.copy(), mjd.qvel.copy())

        def one_step():
            mjd.qpos[:], mjd.qvel[:] = step_state
            ms.mujoco.mj_step(mjm, mjd)

        t_mj_step = median_time(one_step, repeats, 2000)
        ms.set_state(mjs, x, xd)
        t_mj_fwd = median_time(lambda: ms.mujoco.mj_forward(mjm, mjd), repeats, 2000)
        qacc = ms.forward(mjs, x, xd)[2]
        mj_agree = float(np.max(np.abs(ms.task_acceleration(mjs, *step_state, qacc) - xdd)) / np.max(np.abs(xdd)))
        mj = dict(mj_step_s=t_mj_step, mj_forward_s=t_mj_fwd, relative_acceleration_difference=mj_agree,
                  settings={k: v for k, v in mjs.settings.items() if k != "dt"})
        for dt in MUJOCO_STEPS:
            sysm = ms.build(dt=dt)
            try:
                run = ms.simulate(sysm, X0, t_end=1.0, samples=100)
                dev = float(np.max(np.abs(run.pose - R)))
            except (FloatingPointError, ValueError) as exc:
                mj_rows.append(dict(method="mujoco-rk4", dt=dt, failed=str(exc)))
                continue
            loops, calls = [], []
            for _ in range(max(1, repeats // 2)):
                t0 = time.perf_counter()
                loops.append(ms.simulate(sysm, X0, t_end=1.0, samples=100).seconds)
                calls.append(time.perf_counter() - t0)
            mj_rows.append(dict(method="mujoco-rk4", dt=dt, steps=run.steps, seconds=statistics.median(loops),
                                call_seconds=statistics.median(calls),
                                step_us=1e6 * statistics.median(loops) / run.steps, pose_deviation=dev,
                                loop_position=run.max_violation, loop_velocity=run.max_velocity_violation,
                                solref=sysm.settings["solref"]))

    # --- pmdyn runs -------------------------------------------------------------------------------------
    def pmdyn_run(tol):
        return pmdyn.simulate(X0, formulation="ecs-task", method="rkf45", rtol=tol, atol=tol, t_end=1.0,
                              samples=100)

    # as far as the Pinocchio pairing (1e-7) and the most accurate MuJoCo run need
    target = min([1e-7] + [r["pose_deviation"] for r in mj_rows if "failed" not in r])
    pm_rows = []
    for tol in RKF45_TOLS:
        tr = pmdyn_run(tol)
        dev = float(np.max(np.abs(tr.pose - R)))
        integration = []
        secs = median_time(lambda: integration.append(pmdyn_run(tol).seconds), repeats)
        chk = pmdyn.simulate(X0, formulation="ecs-task", method="rkf45", rtol=tol, atol=tol, t_end=1.0,
                             samples=100, checks=True).checks
        pm_rows.append(dict(method="rkf45", tol=tol, seconds=secs, integration_seconds=statistics.median(integration),
                            nfev=tr.nfev, pose_deviation=dev,
                            loop_position=float(np.max(chk[:, 0])), loop_velocity=float(np.max(chk[:, 1]))))
        if dev <= target:
            break

    # --- Pinocchio runs ---------------------------------------------------------------------------------
    pin_rows = []
    for dt in RK4_STEPS:
        try:
            run = ps.simulate_rk4(peer, X0, t_end=1.0, dt=dt, samples=100)
            dev = float(np.max(np.abs(run.pose - R)))
        except (SimulationError, FloatingPointError, ValueError, RuntimeError) as exc:
            pin_rows.append(dict(method="rk4", dt=dt, failed=str(exc)))
            continue
        if not np.isfinite(dev):
            pin_rows.append(dict(method="rk4", dt=dt, failed="non-finite state"))
            continue
        secs = median_time(lambda: ps.simulate_rk4(peer, X0, t_end=1.0, dt=dt, samples=100), max(1, repeats // 2))
        viol = run.violation.max(axis=0)
        pin_rows.append(dict(method="rk4", dt=dt, steps=run.steps, calls=4 * run.steps, seconds=secs,
                             pose_deviation=dev, loop_position=float(viol[0]), loop_velocity=float(viol[1])))
        if dev <= 1e-7:
            break

    def cheapest(rows, level):
        ok = [r for r in rows if "failed" not in r and r["pose_deviation"] <= level]
        return min(ok, key=lambda r: r["seconds"]) if ok else None

    thesis_level = pm_rows[0]["pose_deviation"]
    pairs = {}
    for name, level in (("thesis_rkf45_accuracy", thesis_level), ("1e-7", 1e-7)):
        a, b = cheapest(pm_rows, level), cheapest(pin_rows, level)
        pairs[name] = dict(level=level, pmdyn=a, pinocchio=b,
                           ratio=(a["seconds"] / b["seconds"]) if a and b else None)

    # MuJoCo at equal accuracy: pmdyn's loosest tolerance whose deviation is <= MuJoCo's
    mj_pairs = []
    for r in mj_rows:
        if "failed" in r:
            continue
        a = next((p for p in pm_rows if p["pose_deviation"] <= r["pose_deviation"]), None)
        mj_pairs.append(dict(dt=r["dt"], level=r["pose_deviation"], pmdyn_tol=a["tol"] if a else None,
                             pmdyn_integration_seconds=a["integration_seconds"] if a else None,
                             pmdyn_seconds=a["seconds"] if a else None, mujoco_seconds=r["seconds"],
                             mujoco_call_seconds=r["call_seconds"],
                             ratio=a["integration_seconds"] / r["seconds"] if a else None,
                             ratio_calls=a["seconds"] / r["call_seconds"] if a else None))

    machine = dict(python=sys.version.split()[0], platform=platform.platform(), processor=platform.processor(),
                   numpy=np.__version__, pinocchio=pin.__version__,
                   mujoco=ms.mujoco.__version__ if ms.available() else None)
    out = dict(machine=machine,
               per_call=dict(pinocchio_constraintDynamics_s=t_pin, pmdyn_ecs_task_rhs_s=t_rhs,
                             ratio=t_rhs / t_pin, relative_acceleration_difference=agree),
                             reference=dict(method="dop853", rtol=1e-12, atol=1e-12, nfev=ref.nfev,
                             seconds=ref.seconds),
                             pmdyn_runs=pm_rows, pinocchio_runs=pin_rows, equal_accuracy=pairs,
                             settings=peer.settings)
    if mj is not None:
        out["mujoco"] = dict(per_step=mj, runs=mj_rows, equal_accuracy=mj_pairs)
    else:
        out["mujoco"] = dict(skipped=f"MuJoCo not importable: {ms.IMPORT_ERROR}")

    print(f"machine: {machine}")
    print(f"per call: Pinocchio constraintDynamics {t_pin * 1e6:8.1f} us | pmdyn ECS->task rhs "
          f"{t_rhs * 1e6:8.1f} us | pmdyn/pin = {t_rhs / t_pin:.2f} (target <= 0.2) | "
          f"acceleration agreement {agree:.1e}")
    print("1 s free fall, pose deviation from DOP853 1e-12 (max |x - x_ref|), loop closure (m, m/s):")
    for r in pm_rows:
        print(f"  pmdyn rkf45 tol={r['tol']:.0e}: {r['seconds'] * 1e3:8.1f} ms, nfev {r['nfev']:5d}, "
              f"dev {r['pose_deviation']:.1e}, loop {r['loop_position']:.1e} / {r['loop_velocity']:.1e}")
    print_rk4_rows("pinocchio", pin_rows, lambda r: f"{r['seconds'] * 1e3:8.1f} ms, {r['calls']:5d} calls, ")
    for name, p in pairs.items():
        a, b = p["pmdyn"], p["pinocchio"]
        if a and b:
            print(f"equal accuracy ({name}, dev <= {p['level']:.1e}): pmdyn {a['seconds'] * 1e3:.1f} ms vs "
                  f"Pinocchio {b['seconds'] * 1e3:.1f} ms, pmdyn/pin = {p['ratio']:.2f}")
        else:
            print(f"equal accuracy ({name}): not reached by {'pmdyn' if not a else 'Pinocchio'}")
    if mj is None:
        print(f"MuJoCo rows skipped (not importable: {ms.IMPORT_ERROR})")
    else:
        print(f"MuJoCo: mj_step (RK4, 4 forward evaluations) {mj['mj_step_s'] * 1e6:8.1f} us | mj_forward "
              f"{mj['mj_forward_s'] * 1e6:8.1f} us | acceleration agreement {mj['relative_acceleration_difference']:.1e} "
              f"(soft constraints, d = {mj['settings']['solimp'][0]})")
        print_rk4_rows("mujoco", mj_rows, lambda r: f"{r['seconds'] * 1e3:8.1f} ms stepping "
                       f"({r['call_seconds'] * 1e3:.1f} ms call), {r['steps']:5d} steps, {r['step_us']:.1f} us/step, ")
        for p in mj_pairs:
            if p["pmdyn_tol"] is None:
                print(f"equal accuracy (MuJoCo dt={p['dt']:.1e}, dev <= {p['level']:.1e}): not reached by pmdyn")
            else:
                print(f"equal accuracy (MuJoCo dt={p['dt']:.1e}, dev <= {p['level']:.1e}): pmdyn rkf45 "
                      f"tol={p['pmdyn_tol']:.0e} {p['pmdyn_integration_seconds'] * 1e3:.1f} ms vs MuJoCo "
                      f"{p['mujoco_seconds'] * 1e3:.1f} ms, pmdyn/MuJoCo = {p['ratio']:.2f} "
                      f"(whole calls {p['ratio_calls']:.2f})")
    Path(args.out).write_text(json.dumps(out, indent=2) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
