"""Acceptance benchmark of the virtual direct shear test (issue 5), printing one table.

Cases (thesis chapters 3.4, 5.1, 6.1): planar joint, isosceles and right-angle saw-tooth joints
of 10° and 20° (3 teeth over L = 60 mm), box 60 × 30 mm, R_min = 0.375 mm, σ_n = 1 MPa,
smooth joints with μ = 0.61 (φ_b = atan 0.61 = 31.38°) and the thesis stiffnesses (lab K / L_rat
1.59), unbreakable bonds (asperities cannot break, so Patton applies). Each row: particles,
steps (seating + shearing), seconds (sample genesis and test separately; wall and CPU), peak
grip and joint shear stress, Patton ``σ_n tan(φ_b + i)``, error of the grip peak against
Patton, grip–joint mismatch. ``--halve`` reruns a case at half the grip speed (quasi-static
check: the peak should change by < 1 %).

Usage::

    python bench/shear.py                          # all five cases, two-block genesis
    python bench/shear.py --cases iso20 --halve    # one case and its half-speed rerun
    python bench/shear.py --genesis inserted --json

Measured 2026-12-13 on this project's 2-core machine (shared, load average 2-5; one thread),
two-block genesis, seed 1, default speed 1.25e-5 R_min per step (4.7 nm), 1 mm of shear:

======== ========= ======== ======= ========= ========= ======= ====== ======
case     particles steps    CPU s   peak grip peak jnt  Patton  err %  g-j %
======== ========= ======== ======= ========= ========= ======= ====== ======
planar   2091      235 930  64.1    0.6104    0.6100    0.6100  +0.07  -0.07
iso10    2088      234 760  58.2    0.8853    0.8852    0.8811  +0.48  -0.02
iso20    2084      233 850  55.3    1.2546    1.2539    1.2519  +0.21  -0.05
right10  2093      235 060  56.9    0.8931    0.8829    0.8811  +1.36  -1.14
right20  2089      234 290  63.3    1.2585    1.2545    1.2519  +0.53  -0.32
======== ========= ======== ======= ========= ========= ======= ====== ======

(MPa; CPU s of the test without the genesis, ~12-16 s CPU per sample; iso20 at half speed,
447 180 steps, 97 s CPU: peak 1.2540 MPa, -0.04 % against full speed.)

Samples are cached in ``--cache`` (default /tmp/jointlab_shear_cache) by case, genesis, R_min
and seed, so that the test timing can be rerun without the genesis.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

CASES = {"planar": (None, 0.0), "iso10": ("isosceles", 10.0), "iso20": ("isosceles", 20.0),
         "right10": ("right", 10.0), "right20": ("right", 20.0)}


def build_or_load(case, genesis, radius_min, seed, cache):
    from dem.shearbox.sample import build_sample, load_sample, sawtooth_profile

    kind, angle = CASES[case]
    path = Path(cache) / f"{case}_{genesis}_r{radius_min:.4g}_s{seed}.npz"
    if path.exists() and Path(f"{path}.sample.json").exists():
        return load_sample(path), 0.0, 0.0, True
    if kind is None:
        x, z = np.array([0.0, 0.060]), np.zeros(2)
    else:
        x, z = sawtooth_profile(kind, angle, n_teeth=3, length=0.060, drop_width=radius_min)
    clock, cpu = time.perf_counter(), time.process_time()
    sample = build_sample(x, z, genesis=genesis, radius_min=radius_min, seed=seed, strong_bonds=True)
    wall, cpu = time.perf_counter() - clock, time.process_time() - cpu
    Path(cache).mkdir(parents=True, exist_ok=True)
    sample.save(path)
    return load_sample(path), wall, cpu, False


def run_case(case, genesis, radius_min, seed, cache, shear_displacement, speed_factor=1.0, out=None):
    from dem.shearbox.test import DEFAULT_STEP_FRACTION, ShearTestConfig, run_shear_test, write_result
    from profiles.criteria import patton_shear_strength

    sample, genesis_wall, genesis_cpu, cached = build_or_load(case, genesis, radius_min, seed, cache)
    step = DEFAULT_STEP_FRACTION * float(sample.material.radius_min) * speed_factor
    config = ShearTestConfig(normal_stress=1e6, shear_displacement=shear_displacement, displacement_per_step=step)
    ds = run_shear_test(sample, config)
    if out:
        write_result(ds, Path(out) / f"{case}_{genesis}_x{speed_factor:g}.nc")
    _kind, angle = CASES[case]
    patton = float(patton_shear_strength(1e6, sample.joint.basic_friction_deg, angle))
    a = ds.attrs
    return {"case": case, "genesis": genesis, "speed_factor": speed_factor, "particles": a["particles"],
            "steps": a["steps"], "seating_steps": a["seating_steps"], "shear_steps": a["shear_steps"],
            "genesis_wall_s": genesis_wall, "genesis_cpu_s": genesis_cpu, "sample_cached": cached,
            "test_wall_s": a["wall_seconds"], "test_cpu_s": a["cpu_seconds"],
            "peak_grip_pa": a["peak_shear_stress_grip_pa"], "peak_joint_pa": a["peak_shear_stress_joint_pa"],
            "u_peak_m": a["shear_displacement_at_peak_m"], "patton_pa": patton,
            "error_pct": 100.0 * (a["peak_shear_stress_grip_pa"] - patton) / patton,
            "mismatch_pct": a["grip_joint_mismatch_pct"], "dilation_deg": a["peak_dilation_angle_deg"],
            "displacement_per_step_m": a["displacement_per_step_m"]}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", default="planar,iso10,iso20,right10,right20")
    parser.add_argument("--genesis", default="two-block", choices=["two-block", "inserted"])
    parser.add_argument("--rmin", type=float, default=0.375e-3)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--shear-displacement", type=float, default=1e-3)
    parser.add_argument("--halve", action="store_true", help="rerun each case at half the grip speed")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--cache", default="/tmp/jointlab_shear_cache")
    parser.add_argument("--out", default=None, help="folder for the netCDF histories")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    import numba

    numba.set_num_threads(args.threads)
    rows = []
    for case in args.cases.split(","):
        if case not in CASES:
            parser.error(f"unknown case {case!r}; expected {', '.join(CASES)}")
        rows.append(run_case(case, args.genesis, args.rmin, args.seed, args.cache, args.shear_displacement,
                             out=args.out))
        if args.halve:
            rows.append(run_case(case, args.genesis, args.rmin, args.seed, args.cache, args.shear_displacement,
                                 speed_factor=0.5, out=args.out))
            full, half = rows[-2]["peak_grip_pa"], rows[-1]["peak_grip_pa"]
            rows[-1]["halving_change_pct"] = 100.0 * (half - full) / full
        print(json.dumps(rows[-1]), file=sys.stderr, flush=True)
    if args.json:
        print(json.dumps(rows, indent=1))
        return 0
    print(f"jointlab shear bench: genesis {args.genesis}, R_min {args.rmin * 1e3:.3f} mm, sigma_n 1 MPa, "
          f"{args.shear_displacement * 1e3:g} mm shear, {args.threads} thread(s), load average "
          f"{os.getloadavg()[0]:.1f}")
    print(f"{'case':8} {'speed':>5} {'particles':>9} {'steps':>7} {'gen s':>6} {'test s':>7} {'test cpu':>8} "
          f"{'peak grip':>9} {'peak jnt':>9} {'Patton':>8} {'err %':>6} {'g-j %':>6} {'u_pk mm':>7} {'half %':>6}")
    for r in rows:
        print(f"{r['case']:8} {r['speed_factor']:5.2f} {r['particles']:9d} {r['steps']:7d} {r['genesis_wall_s']:6.0f} "
              f"{r['test_wall_s']:7.1f} {r['test_cpu_s']:8.1f} {r['peak_grip_pa'] / 1e6:9.4f} "
              f"{r['peak_joint_pa'] / 1e6:9.4f} {r['patton_pa'] / 1e6:8.4f} {r['error_pct']:6.2f} "
              f"{r['mismatch_pct']:6.2f} {r['u_peak_m'] * 1e3:7.3f} "
              f"{r.get('halving_change_pct', math.nan):6.2f}")
    print("stresses in MPa; err = (peak grip - Patton) / Patton; g-j = (peak joint - peak grip) / peak grip; "
          "half = peak change when the grip speed is halved; gen s = sample genesis wall seconds (0: cached)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
