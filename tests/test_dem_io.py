"""Save / load / continue is bit-identical to an uninterrupted run; bad files are rejected clearly."""

import dataclasses
import json

import numpy as np
import pytest

from dem.errors import DEMInputError
from dem.joint_rule import JointRule
from dem.simulation import Simulation


def scenario():
    """Frictional, bonded and moving-wall run with gravity and rebuilds."""
    rng = np.random.default_rng(7)
    gx, gy = np.meshgrid(np.arange(12), np.arange(6))
    position = np.stack([gx.ravel(), gy.ravel()], 1) * 2e-3 + 1.5e-3 + rng.uniform(-1e-4, 1e-4, (72, 2))
    radius = rng.uniform(0.95e-3, 1.05e-3, 72)
    sim = Simulation.from_arrays(position, radius, kn=2e6, ks=1e6, friction=0.5, density=2650.0, damping=0.7,
                                 gravity=(0.0, -9.81), dt=2e-6, velocity=rng.normal(0, 0.05, (72, 2)))
    sim.add_wall((0, 0), (0.03, 0), kn=2e6, friction=0.5)
    sim.add_wall((0, 0), (0, 0.03), kn=2e6, friction=0.5)
    sim.add_wall((0.026, 0), (0.026, 0.03), kn=2e6, friction=0.5, velocity=(-0.01, 0.0))
    sim.run(1)
    pairs = sim.touching_pairs(max_gap=0.0)[:20]
    strength = np.where(np.arange(len(pairs)) % 2 == 0, 3e3, 2e5)  # every other bond weak: some break
    sim.install_bonds(pairs, kn_bar=1e9, ks_bar=4e8, tensile_strength=strength, shear_strength=strength)
    return sim


def assert_same(a, b):
    for block in ("balls", "walls", "contacts", "wall_contacts"):
        x, y = getattr(a.state, block), getattr(b.state, block)
        for name in x.SPEC:
            np.testing.assert_array_equal(getattr(x, name), getattr(y, name), err_msg=f"{block}.{name}")
    assert a.state.step == b.state.step and a.state.time == b.state.time
    assert a.energy() == b.energy()
    for name, values in a.crack_log().items():
        np.testing.assert_array_equal(values, b.crack_log()[name], err_msg=f"crack_log.{name}")


def test_save_load_continue_is_bit_identical(tmp_path):
    reference = scenario()
    reference.run(3000)
    interrupted = scenario()
    interrupted.run(130)
    path = tmp_path / "state.npz"
    interrupted.save(path)
    restored = Simulation.load(path)
    restored.run(2870)
    assert_same(restored, reference)
    # something happened worth preserving, bond breaks on both sides of the save included
    assert (reference.state.contacts.pb_state != 0).any() or (reference.state.contacts.slip_work > 0).any()
    steps = reference.crack_log()["step"]
    assert np.any(steps <= 130) and np.any(steps > 130)


def test_saved_file_is_complete_and_atomic(tmp_path):
    sim = scenario()
    path = tmp_path / "state.npz"
    sim.save(path)
    assert path.exists()
    assert not any(p.name.endswith(".tmp") for p in tmp_path.iterdir())
    restored = Simulation.load(path)
    assert restored.state.params.to_json_dict() == sim.state.params.to_json_dict()
    assert_same(restored, sim)


def test_load_errors_name_the_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="missing.npz"):
        Simulation.load(tmp_path / "missing.npz")
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"not a zip file")
    with pytest.raises(DEMInputError, match="junk.npz"):
        Simulation.load(junk)
    other = tmp_path / "other.npz"
    np.savez(other, x=np.zeros(3))
    with pytest.raises(DEMInputError, match="header"):
        Simulation.load(other)


def test_file_with_the_joint_rule_among_the_parameters_loads_it(tmp_path):
    # files written before the joint rule had its own settings hold them as Parameters fields
    profile = np.array([[-0.1, 0.0], [0.2, 0.01]])
    sim = scenario()
    sim.state.joint_rule = JointRule(enabled=True, profile=profile, upper_block=3, kn=1e9, ks=4e8, friction=0.3,
                                     bonded=True, tensile=2e5)
    sim.save(tmp_path / "new.npz")
    with np.load(tmp_path / "new.npz") as data:
        arrays = {name: data[name] for name in data.files}
    header = json.loads(bytes(arrays["header"]).decode("utf-8"))
    rule = header.pop("joint_rule")
    legacy = {"enabled": "joint_rule", "profile": "joint_profile", "upper_block": "upper_block"}
    header["params"].update({legacy.get(name, "sj_" + name): value for name, value in rule.items()})
    arrays["header"] = np.frombuffer(json.dumps(header).encode("utf-8"), dtype=np.uint8)
    np.savez(tmp_path / "old.npz", **arrays)
    old, new = Simulation.load(tmp_path / "old.npz"), Simulation.load(tmp_path / "new.npz")
    assert old.state.params == new.state.params
    np.testing.assert_array_equal(old.state.joint_rule.profile, profile)
    assert dataclasses.asdict(old.state.joint_rule).keys() == dataclasses.asdict(new.state.joint_rule).keys()
    for name in ("enabled", "upper_block", "kn", "ks", "friction", "bonded", "tensile", "radius_multiplier"):
        assert getattr(old.state.joint_rule, name) == getattr(new.state.joint_rule, name)
