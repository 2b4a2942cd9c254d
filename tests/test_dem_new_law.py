"""A contact law is one module plus its registration.

The test copies the engine into a temporary folder, adds a toy law there the way the
checklist of :mod:`dem.laws.registry` says (one new module ``dem/laws/toy_spring.py``, its
entry in ``LAWS`` and its branch in :func:`dem.laws.dispatch.update_contact`, nothing
else), and runs a head-on collision of two disks held by it in a fresh interpreter (its
own Numba cache, so the copied engine compiles from scratch). The toy law is a normal
spring whose stiffness is a per-contact field, ``F_n = k_toy δ``, with no shear force:
the collision then has the closed form of an undamped linear oscillator.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

TOY_LAW = '''
"""Toy contact law: a normal spring of per-contact stiffness, no shear force."""

import numpy as np
from numba import njit

from .base import F8, ContactLaw


@njit(cache=True, inline="always")
def toy_spring_force(stiffness, overlap):
    """Normal force (N, compression positive): ``k δ`` while the disks overlap, else 0."""
    return stiffness * overlap if overlap > 0.0 else 0.0


@njit(cache=True)
def strain_energy_sum(C, rows, thickness):
    total = 0.0
    for k in range(C.toy_k.shape[0]):
        if rows[k] and C.toy_k[k] > 0.0:
            total += 0.5 * C.toy_fn[k] ** 2 / C.toy_k[k]
    return total


def stiffness(c, rows, touching, arm_a, arm_b, thickness):
    return np.where(rows & touching, c.toy_k, 0.0), 0.0, 0.0


def install(contacts, rows, stiffness, toy_kind):
    contacts.kind[rows] = toy_kind
    contacts.toy_k[rows] = stiffness
    contacts.toy_fn[rows] = 0.0


LAW = ContactLaw(name="toy_spring", fields={"toy_k": (F8, 0.0), "toy_fn": (F8, 0.0)}, written=("toy_fn",),
                 strain_term="strain_toy_spring", strain_energy=strain_energy_sum, stiffness=stiffness)
'''

DISPATCH_IMPORT = '''from .registry import CF_TOY_FN, CF_TOY_K, KIND_OF
from .toy_spring import toy_spring_force

TOY_SPRING = KIND_OF["toy_spring"]
'''

DISPATCH_BRANCH = '''    elif kind == TOY_SPRING:
        fn = toy_spring_force(F[CF_TOY_K][k], overlap)
        F[CF_TOY_FN][k] = fn
        fx = fn * nx
        fy = fn * ny
'''

RUN = '''
import json, sys
import numpy as np
from dem.laws import toy_spring
from dem.laws.registry import KIND_OF
from dem.simulation import Simulation
from dem.timestep import ball_stiffness

radius, density, stiffness, speed, dt = 1e-3, 2650.0, 2e6, 0.05, 2e-8
sim = Simulation.from_arrays([[0.0, 0.0], [2 * radius + 2e-6, 0.0]], [radius, radius], kn=1e9, density=density,
                             damping=0.0, dt=dt, skin=1e-4, velocity=[[speed, 0.0], [-speed, 0.0]])
rows = sim.contact_rows([[0, 1]])
toy_spring.install(sim.state.contacts, rows, stiffness, KIND_OF["toy_spring"])
mass = float(sim.state.balls.mass[0])
sim.reset_energy()
touching_steps, max_overlap, worst_balance, k_tran = 0, 0.0, 0.0, None
for _ in range(40000):
    sim.run(1)
    b = sim.state.balls
    overlap = 2 * radius - float(np.hypot(*(b.position[1] - b.position[0])))
    if overlap > 0.0:
        touching_steps += 1
        if k_tran is None:
            k_tran = ball_stiffness(sim.state)[0].tolist()
    max_overlap = max(max_overlap, overlap)
    energy = sim.energy()
    worst_balance = max(worst_balance, abs(energy["balance_error"]))
    if overlap < -1e-6 and touching_steps:
        break
print(json.dumps({"kind": int(sim.state.contacts.kind[rows[0]]), "mass": mass, "touching_steps": touching_steps,
                  "max_overlap": max_overlap, "velocity": sim.state.balls.velocity.tolist(),
                  "kinetic0": mass * speed ** 2, "worst_balance": worst_balance,
                  "strain_terms": sorted(k for k in energy if k.startswith("strain_")),
                  "k_tran": k_tran}))
'''


def _insert_once(text: str, anchor: str, addition: str, before: bool = True) -> str:
    assert text.count(anchor) == 1, anchor
    return text.replace(anchor, addition + anchor if before else anchor + addition)


@pytest.mark.slow
def test_toy_law_added_in_one_module_and_its_registration_runs_an_analytic_collision(tmp_path):
    shutil.copytree(ROOT / "dem", tmp_path / "dem", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copytree(ROOT / "profiles", tmp_path / "profiles", ignore=shutil.ignore_patterns("__pycache__"))
    laws = tmp_path / "dem" / "laws"
    (laws / "toy_spring.py").write_text(TOY_LAW)
    registry = (laws / "registry.py").read_text()
    registry = _insert_once(registry, "from . import linear, parallel_bond, smooth_joint",
                            ", toy_spring", before=False)
    registry = _insert_once(registry, "LAWS = (linear.LAW, parallel_bond.LAW, smooth_joint.LAW",
                            ", toy_spring.LAW", before=False)
    (laws / "registry.py").write_text(registry)
    dispatch = (laws / "dispatch.py").read_text()
    dispatch = _insert_once(dispatch, "\n\n@njit(cache=True, inline=\"always\", error_model=\"numpy\")\ndef update_contact",
                            "\n" + DISPATCH_IMPORT.rstrip("\n"))
    dispatch = _insert_once(dispatch, "    else:\n        # linear part (LINEAR and BONDED)\n", DISPATCH_BRANCH)
    (laws / "dispatch.py").write_text(dispatch)

    env = dict(os.environ, PYTHONPATH=str(tmp_path), NUMBA_CACHE_DIR=str(tmp_path / "numba_cache"),
               NUMBA_NUM_THREADS="1")
    done = subprocess.run([sys.executable, "-c", textwrap.dedent(RUN)], cwd=tmp_path, env=env, capture_output=True,
                          text=True, timeout=900)
    assert done.returncode == 0, done.stderr[-3000:]
    result = json.loads(done.stdout.strip().splitlines()[-1])

    radius, stiffness, speed, dt = 1e-3, 2e6, 0.05, 2e-8
    reduced_mass = result["mass"] / 2.0
    omega = math.sqrt(stiffness / reduced_mass)
    assert result["kind"] == 3  # the next kind after the three laws of the engine
    # half a period of the oscillator in contact, rebound at the approach speed (elastic, no shear)
    assert result["touching_steps"] * dt == pytest.approx(math.pi / omega, rel=2e-3)
    assert result["max_overlap"] == pytest.approx(2 * speed / omega, rel=2e-3)
    velocity = result["velocity"]
    assert velocity[0][0] == pytest.approx(-speed, rel=1e-3) and velocity[1][0] == pytest.approx(speed, rel=1e-3)
    assert abs(velocity[0][1]) < 1e-12 and abs(velocity[1][1]) < 1e-12
    # the law's own energy term is in the ledger, which balances through the collision
    assert "strain_toy_spring" in result["strain_terms"]
    assert result["worst_balance"] < 1e-3 * result["kinetic0"]
    # its stiffness is what the timestep estimate sees on both disks while they touch
    assert result["k_tran"] == [stiffness, stiffness]
