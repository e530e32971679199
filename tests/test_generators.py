"""Generated records: friction at the plateaus against the truth file's F_ss, and more."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ident.data.generators import generate_constant_velocity, generate_frf, generate_presliding
from ident.modelfile import model_from_dict


def plateau_windows(v_ref: np.ndarray, min_len: int) -> list[slice]:
    """Second halves of the runs where the reference velocity is constant and non-zero."""
    flat = (np.abs(np.diff(v_ref, prepend=v_ref[0])) < 1e-12) & (np.abs(v_ref) > 0)
    edges = np.flatnonzero(np.diff(np.r_[0, flat.astype(int), 0]))
    return [slice((a + b) // 2, b) for a, b in zip(edges[::2], edges[1::2]) if b - a >= min_len]


@pytest.fixture(scope="module")
def constant_velocity():
    return generate_constant_velocity(seed=3)


def test_plateau_forces_match_truth_steady_state(constant_velocity) -> None:
    exp = constant_velocity
    d = exp.dataset
    truth = model_from_dict(exp.truth)
    v_ref = np.gradient(d.reference, d.sample_time)
    windows = plateau_windows(v_ref, min_len=200)
    speeds = exp.truth["generator"]["plateau_velocities"]
    assert len(windows) == 2 * len(speeds)  # every plateau, both directions
    rel = []
    for w in windows:
        v = float(np.mean(v_ref[w]))
        expected = float(truth.model.steady_state(v))
        # Motor force = friction in steady motion (a = 0); the 0.05 N noise averages out.
        measured = float(np.mean(d.force[w]))
        rel.append(abs(measured - expected) / abs(expected))
    print(f"plateau force vs F_ss of the truth: max rel. error {max(rel) * 100:.4f} % over {len(rel)} plateaus")
    assert max(rel) < 1e-3


def test_presliding_stays_inside_range_then_slides() -> None:
    exp = generate_presliding(seed=1)
    d = exp.dataset
    gen = exp.truth["generator"]
    nested = d.time < d.time[-1] - gen["gross_cycles"] / gen["gross_frequency"] - 1.0
    # Nested part: the axis moves by micrometres only, with at least 10 reversals.
    assert np.abs(d.position[nested]).max() < 1.2 * gen["amplitudes"][0]
    dx = np.diff(d.reference[nested])
    reversals = np.count_nonzero(np.diff(np.sign(dx[np.abs(dx) > 0])) != 0)
    assert reversals >= 2 * len(gen["amplitudes"]) - 1
    # Gross sliding reaches the Coulomb level.
    assert np.abs(d.friction[~nested]).max() > 0.95 * exp.truth["parameters"]["F_s"]["value"]


def test_frf_run_never_reverses() -> None:
    exp = generate_frf(seed=2)
    gen = exp.truth["generator"]
    resp = exp.response
    during = (resp.t >= gen["excitation_start"]) & (resp.t < gen["excitation_stop"])
    assert resp.velocity[during].min() > 0.1 * gen["velocity"]
    assert np.std(resp.motor_force[during]) > 1.0  # the multisine is there


def test_seeds_change_noise_only(constant_velocity) -> None:
    other = generate_constant_velocity(seed=4)
    a, b = constant_velocity.dataset, other.dataset
    np.testing.assert_array_equal(a.position, b.position)
    assert 0.03 < np.std(a.force - b.force) / np.sqrt(2) < 0.07  # 0.05 N noise, independent


@pytest.mark.parametrize("name", ["constant-velocity", "presliding", "presliding-heldout", "frf"])
def test_shipped_records_are_what_the_generators_make(name: str) -> None:
    # The defaults in data/ are `ident generate all` (seed 0) on the compiled kernel; regenerate
    # them when a generator or the kernel changes. The compiled kernel computes the Stribeck level
    # and the GMS relaxation factor with IEEE operations alone (its own exp and pow), so equality
    # is exact; the Python kernel (the math module's exp and pow) agrees to rounding, which the
    # records' encoder quantisation amplifies to noise level.
    from pathlib import Path

    from ident.data.generators import generate
    from ident.data.loaders import load_record
    from ident.kernels import native

    if native.load() is None:
        pytest.skip("the shipped records are the compiled kernel's")

    root = Path(__file__).resolve().parents[1] / "data"
    shipped = load_record(root / f"{name.replace('-', '_')}.csv")
    fresh = generate(name, seed=0).dataset
    for column in ("time", "position", "force", "reference", "friction"):
        np.testing.assert_array_equal(getattr(shipped, column), getattr(fresh, column), err_msg=column)


def test_heldout_truth_records_the_given_seed_and_its_noise_seed() -> None:
    """The held-out record's noise is drawn with seed + 1000, but its truth file (and the dataset's meta)
    give the seed the user gave, with the noise seed beside it under its own name; the noise is that
    of seed + 1000 (the shipped record stays the same)."""
    from ident.data.generators import HELD_OUT_PRESLIDING, generate

    exp = generate("presliding-heldout", seed=3)
    generator = exp.truth["generator"]
    assert (generator["seed"], generator["noise_seed"], exp.dataset.meta["seed"]) == (3, 1003, 3)
    assert "(seed 3)" in exp.truth["fit"]["source"]
    same_noise = generate_presliding(seed=1003, experiment_name="presliding-heldout", **HELD_OUT_PRESLIDING)
    np.testing.assert_array_equal(exp.dataset.force, same_noise.dataset.force)
    assert "noise_seed" not in same_noise.truth["generator"] and same_noise.truth["generator"]["seed"] == 1003
    assert "noise_seed" not in generate("presliding", seed=3).truth["generator"]


def test_a_joints_truth_file_names_a_joints_words_and_units() -> None:
    """A record read as a joint's (generate --rotary) has the descriptions of a joint in its truth file,
    as a fitted rotary file has; read back as linear, the linear words return."""
    from ident.data.generators import generate

    exp = generate("presliding")
    joint = exp.on_axis("rotary").truth["parameters"]
    assert joint["mass"]["description"] == "moment of inertia of the joint" and joint["mass"]["unit"] == "kg m^2"
    assert joint["force_limit"]["description"] == "motor torque saturation, |tau_motor| <= force_limit"
    assert joint["W"]["description"] == "break-away torque of each element, alpha_i F_s (list)"
    assert joint["W"]["unit"] == "N m" and joint["k"]["unit"] == "N m/rad"
    words = json.dumps(joint)
    assert "force saturation" not in words and "mass of the axis" not in words and "break-away force" not in words
    back = exp.on_axis("rotary").on_axis("linear").truth
    assert back["parameters"] == exp.truth["parameters"] and "axis_kind" not in back
