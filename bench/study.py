"""Benchmark of a resolution study (issue 6): the bundled scan's mid profile at several steps,
σ_n = 1 MPa, run through a LocalCluster with 1 and with 2 worker processes; prints wall times.

Full study (the issue's target: <= 15 min on 2 cores)::

    python bench/study.py                      # steps 0.5 1 1.5 3 10 mm, R_min rule, 30 mm box, 1 mm shear

R_min per step is :func:`studies.study.radius_for_step` (min(0.375 mm, max(0.1 mm, step/10))):
0.1 mm at 0.5 and 1 mm, 0.15 mm at 1.5 mm, 0.3 mm at 3 mm, 0.375 mm at 10 mm; the samples of the
steps finer than 0.375 mm are graded (R_min in a band along the joint, 0.375 mm in the bulk;
``--uniform`` turns that off).

A reduced run (fixed coarse R_min, a lower box, less shear) for a quick figure::

    python bench/study.py --steps 3 10 --rmin 0.375e-3 --height 0.02 --shear-displacement 0.3e-3

Session 1 (2026-12-13 morning, grip advance 1.25e-5 R_min per step, box load 1-5):
steps 3 and 10 mm at R_min 0.375 mm, 20 mm box, 0.3 mm shear: 75.2 s wall with 1 worker, 52.9 s
with 2; steps 1.5, 3, 10 mm at the R_min rule, 30 mm box, 1 mm shear: 377.7 s (1 worker),
397.1 s (2 workers; the 1.5 mm run is most of the work).

Session 2 (11:15 UTC, dem/ at commit b89d2d7: fused contact/motion kernel, grip advance
2.5e-5 R_min per step with the grip damper; box shared with four other jobs, load average 6-7):
``python bench/study.py --steps 3 10 --workers 2 1 --estimate-full`` (R_min 0.375 mm, 30 mm box,
1 mm shear, σn = 1 MPa; 1982 and 1752 disks, ~126 k DEM steps each):

======= ====== =================== ================================================
workers wall s sum of run walls s  per run (shear test + genesis, s)
======= ====== =================== ================================================
2       181.6  324.1               both at once on the loaded box
1       199.3  194.5               3 mm: 82.1 + 32.8, 10 mm: 57.2 + 22.4
======= ====== =================== ================================================

Peaks 0.866 and 0.783 MPa, bit-identical with 1 and 2 workers; both still at the end of the 1 mm
of shear (the 10 mm curve rises steeply to 0.72 MPa at 0.3 mm, then creeps ~1 % per 0.1 mm), so
``--stop-after-peak`` does not fire on this scan at these settings (measured: no run stopped).

Check of the cost model at a finer R_min (11:45 UTC, load average 4): ``--steps 1.5 --workers 1``
(R_min 0.25 mm): 4577 disks, 186 k steps, shear test 155.7 s + genesis 54.5 s (peak 1.085 MPa,
again at the end of the 1 mm); the model from the 3/10 mm runs had predicted ~250 s + ~54 s at
load 6-7 (per unit cost 2.9e-8 s here against 3.9-4.9e-8 s there). Scaled from this run by the
cost model (×14.1 shear, ×6.25 genesis), the 0.5 mm run is ~2 200 s + ~340 s at load 4.

**Full study: estimated, not run** (the box was shared). ``--estimate-full`` scales the measured
shear-test seconds by :attr:`studies.study.RunSpec.estimated_cost` (particles × steps ∝
L H s / R_min³) and the genesis seconds by the particle count, and schedules largest first
(:func:`lpt_makespan`). From the table's runs at load 6-7:

========= ======== ========= ==========
step [mm] R_min    particles run [s]
========= ======== ========= ==========
0.5       0.1 mm   ~28 850   ~3 800
1         0.167 mm ~10 390   ~915
1.5       0.25 mm  ~4 580    ~304
3         0.375 mm 1 982     ~103
10        0.375 mm ~1 740    ~90
========= ======== ========= ==========

i.e. ~63 min on 2 workers (bounded by the 0.5 mm run alone) and ~87 min on 1 worker at that
load. The shear-box helper measured these same runs at 25-35 s CPU (shear test), about 0.4× the
loaded wall times here, which puts the quiet-box estimate near 25 min on 2 workers — still above
the issue's 15 min: the 0.5 mm run at R_min 0.1 mm alone is ~25 min on one core. What the study
level adds: one genesis per (profile, step) shared by all normal stresses (no gain with one σn),
largest runs first (the 0.5 mm run starts at once; the others fit beside it on the second worker),
``--threads 2`` for a run above ``Simulation.parallel_min_balls`` (4000) particles (not measurable
on the shared box: two threads there stall at every barrier), and ``--stop-after-peak`` where the
curves level off. Reaching 15 min needs the 0.5 mm run ~2× cheaper (kernel or steps), or a coarser
R_min floor at 0.5 mm.

Each worker count starts from an empty cache (a temporary folder), so every run is computed.
Wall times include the cluster start, the scan reading and the report-free assembling.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))


def lpt_makespan(costs, workers) -> float:
    """Wall time of running jobs of these costs largest first on ``workers`` equal workers
    (each job to the worker that frees first): the runner's schedule."""
    loads = [0.0] * int(workers)
    for cost in sorted(costs, reverse=True):
        k = loads.index(min(loads))
        loads[k] += cost
    return max(loads)


def estimate_full_study(measured, full_plan, workers=(1, 2)) -> dict:
    """Wall time of ``full_plan`` predicted from measured runs.

    Seconds per unit of :attr:`studies.study.RunSpec.estimated_cost` (∝ particles × steps ∝
    L H s / R_min³) are taken from the measured runs (their median), each run of the full plan
    gets that × its cost, plus the measured genesis seconds scaled by particles (∝ R_min⁻²);
    the schedule is largest first (:func:`lpt_makespan`).
    """
    import numpy as np

    per_cost = float(np.median([m["run_wall_seconds"] / m["estimated_cost"] for m in measured]))
    per_particle_genesis = float(np.median([m["genesis_wall_seconds"] / m["particles"] for m in measured]))
    # measured particles per unit of RunSpec.estimated_particles (packing density)
    density = float(np.median([m["particles"] / m["estimated_particles"] for m in measured]))
    runs = []
    for spec in full_plan:
        particles = density * spec.estimated_particles
        runs.append({"step_m": spec.step, "radius_min_m": spec.radius_min, "particles": particles,
                     "seconds": per_cost * spec.estimated_cost + per_particle_genesis * particles})
    costs = [r["seconds"] for r in runs]
    return {"per_cost_seconds": per_cost, "runs": runs,
            "wall_seconds": {int(w): lpt_makespan(costs, w) for w in workers}}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=float, nargs="+", default=[0.5, 1.0, 1.5, 3.0, 10.0], metavar="MM")
    parser.add_argument("--normal-stress", type=float, default=1e6, metavar="PA")
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--rmin", type=float, default=None, metavar="M", help="fixed R_min (default: the rule)")
    parser.add_argument("--uniform", action="store_true", help="uniform samples (default: graded fine steps)")
    parser.add_argument("--height", type=float, default=0.030, metavar="M")
    parser.add_argument("--shear-displacement", type=float, default=1e-3, metavar="M")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--threads", type=int, default=1, help="Numba threads per worker")
    parser.add_argument("--stop-after-peak", action="store_true", help="studies.study.StopAfterPeak (defaults)")
    parser.add_argument("--estimate-full", action="store_true",
                        help="also print the full study's wall time predicted from these runs (1 and 2 workers)")
    parser.add_argument("--out", metavar="STUDY.nc", help="write the (last worker count's) study Dataset here")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)

    from studies.runner import run_study
    from studies.study import DATA_FOLDER, assemble, plan_study

    clock = time.perf_counter()
    plan = plan_study(DATA_FOLDER / "synthetic_joint_scan.txt", steps=[s * 1e-3 for s in args.steps],
                      normal_stresses=[args.normal_stress], radius_min=args.rmin, graded=not args.uniform,
                      height=args.height, shear_displacement=args.shear_displacement, seed=args.seed,
                      stop_rule=True if args.stop_after_peak else None)
    plan_seconds = time.perf_counter() - clock
    rows = []
    peaks = None
    for workers in args.workers:
        with tempfile.TemporaryDirectory(prefix="jointlab_bench_study_") as cache:
            start = time.perf_counter()
            cpu = time.process_time()
            results = run_study(plan, cache_dir=cache, scheduler="local", workers=workers, threads=args.threads,
                                progress=True)
            ds = assemble(plan, results)
            wall = time.perf_counter() - start
        run_wall = ds["run_wall_seconds"].values.ravel() + ds["genesis_wall_seconds"].values.ravel()
        these = ds["peak_shear_stress_grip"].values.ravel().tolist()
        rows.append({"workers": workers, "wall_seconds": wall, "client_cpu_seconds": time.process_time() - cpu,
                     "sum_run_wall_seconds": float(run_wall.sum()), "runs_ok": int(ds.attrs["runs_ok"]),
                     "runs": int(ds.attrs["runs"]), "peaks_pa": these,
                     "identical_to_first": None if peaks is None else these == peaks})
        peaks = these if peaks is None else peaks
    particles = ds["particles"].values.ravel().tolist()
    measured = []
    for spec in plan:
        run = results[spec.key]
        if isinstance(run, dict):
            continue
        at = dict(profile=spec.profile, step=spec.step, normal_stress=spec.normal_stress)
        measured.append({"step_m": spec.step, "radius_min_m": spec.radius_min,
                         "bulk_radius_min_m": spec.bulk_radius_min, "fine_band_m": spec.band_half_width,
                         "particles": int(run.attrs["particles"]), "estimated_particles": spec.estimated_particles,
                         "estimated_cost": spec.estimated_cost,
                         "peak_shear_stress_joint_pa": float(run.attrs["peak_shear_stress_joint_pa"]),
                         "curve_mismatch_to_peak_pct": float(run.attrs.get("curve_mismatch_to_peak_pct", float("nan"))),
                         "peak_at_end": int(run.attrs.get("peak_at_end", 0)),
                         "patton_iavg_pa": float(ds["patton_iavg"].sel(at)),
                         "patton_imax_pa": float(ds["patton_imax"].sel(at)), "steps": int(run.attrs["steps"]),
                         "stopped_early": int(run.attrs.get("stopped_early", 0)),
                         "peak_shear_stress_grip_pa": float(run.attrs["peak_shear_stress_grip_pa"]),
                         "shear_displacement_at_peak_m": float(run.attrs["shear_displacement_at_peak_m"]),
                         "stop_shear_displacement_m": float(run.attrs.get("stop_shear_displacement_m", float("nan"))),
                         "run_wall_seconds": float(run.attrs["wall_seconds"]),
                         "genesis_wall_seconds": float(run.attrs.get("genesis_seconds", 0.0))})
    if args.out:
        from studies.study import write_study

        write_study(ds, args.out)
    estimate = None
    if args.estimate_full and measured:
        full = plan_study(DATA_FOLDER / "synthetic_joint_scan.txt", steps=[0.5e-3, 1e-3, 1.5e-3, 3e-3, 10e-3],
                          normal_stresses=[args.normal_stress], height=args.height, graded=not args.uniform,
                          shear_displacement=args.shear_displacement, seed=args.seed,
                          stop_rule=True if args.stop_after_peak else None)
        estimate = estimate_full_study(measured, full)
    info = {"steps_mm": args.steps, "radius_min_m": ds["radius_min"].values.tolist(), "particles": particles,
            "height_m": args.height, "shear_displacement_m": args.shear_displacement,
            "plan_seconds": plan_seconds, "cpu_count": os.cpu_count(),
            "load_average": os.getloadavg(), "rows": rows, "measured_runs": measured, "estimate_full": estimate,
            "threads": args.threads, "stop_after_peak": bool(args.stop_after_peak)}
    if args.json:
        print(json.dumps(info, indent=1))
        return 0
    print(f"steps {args.steps} mm, R_min {[round(r * 1e3, 3) for r in info['radius_min_m']]} mm, "
          f"particles {particles}, box height {args.height * 1e3:g} mm, shear {args.shear_displacement * 1e3:g} mm; "
          f"scan + plan {plan_seconds:.1f} s; load average {info['load_average'][0]:.1f} on {os.cpu_count()} cores")
    print(f"{'workers':>7} {'wall s':>8} {'sum of run walls s':>18} {'runs ok':>8}  peaks [MPa]  same as 1st")
    for row in rows:
        peaks_text = " ".join(f"{p / 1e6:.3f}" for p in row["peaks_pa"])
        print(f"{row['workers']:>7} {row['wall_seconds']:>8.1f} {row['sum_run_wall_seconds']:>18.1f} "
              f"{row['runs_ok']:>4}/{row['runs']:<3}  {peaks_text}  {row['identical_to_first']}")
    print("  step  R_min  bulk  band particles   steps  test s genesis s  peak g  peak j P(iavg) P(imax) "
          "bounds curve %  u_peak")
    for m in measured:
        bulk = "-" if m["bulk_radius_min_m"] is None else f"{m['bulk_radius_min_m'] * 1e3:.3g}"
        band = "-" if m["bulk_radius_min_m"] is None else f"{m['fine_band_m'] * 1e3:.3g}"
        inside = m["patton_iavg_pa"] <= m["peak_shear_stress_grip_pa"] <= m["patton_imax_pa"]
        print(f"  {m['step_m'] * 1e3:4g} {m['radius_min_m'] * 1e3:6.3g} {bulk:>5} {band:>5} {m['particles']:9d} "
              f"{m['steps']:7d} {m['run_wall_seconds']:7.1f} {m['genesis_wall_seconds']:9.1f} "
              f"{m['peak_shear_stress_grip_pa'] / 1e6:7.3f} {m['peak_shear_stress_joint_pa'] / 1e6:7.3f} "
              f"{m['patton_iavg_pa'] / 1e6:7.3f} {m['patton_imax_pa'] / 1e6:7.3f} {'yes' if inside else 'NO':>6} "
              f"{m['curve_mismatch_to_peak_pct']:7.2f} {m['shear_displacement_at_peak_m'] * 1e3:7.3f}"
              + (" end" if m["peak_at_end"] else "")
              + (f" (stopped at {m['stop_shear_displacement_m'] * 1e3:.3f} mm)" if m["stopped_early"] else ""))
    print("  (mm, MPa; s wall in the worker; bounds: Patton(phi_b + i_avg) <= grip peak <= Patton(phi_b + i_max); "
          "curve: largest |grip - joint| up to the grip peak in % of the peak; end: the peak is the value at the "
          "end of the shear, the curve still rises)")
    if estimate:
        print("full study (steps 0.5 1 1.5 3 10 mm, R_min rule) predicted from these runs:")
        for r in estimate["runs"]:
            print(f"  step {r['step_m'] * 1e3:g} mm: R_min {r['radius_min_m'] * 1e3:.3g} mm, ~{r['particles']:.0f} "
                  f"particles, ~{r['seconds']:.0f} s")
        print("  wall (largest first): " + ", ".join(f"{w} worker(s) {t / 60:.1f} min"
                                                    for w, t in estimate["wall_seconds"].items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
