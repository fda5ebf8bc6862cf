"""The batched plant (sim.physics.batch) against the scalar Quadrotor, step for step."""

import math

import numpy as np
import pytest

from sim.params import Disturbances, Gust, Payload, Push, QuadParams, SensorNoise, SimConfig
from sim.physics.batch import BatchMixer, BatchQuadrotor
from sim.physics.mixer import Mixer
from sim.physics.quadrotor import Quadrotor
from spgc_drone.planning.world import Cylinder, World

CONFIGS = [
    SimConfig(),
    SimConfig(
        disturbances=Disturbances(
            wind=(3.0, -1.0, 0.0), mass_scale=1.3, inertia_scale=0.8, motor_efficiency=0.9, motor_tau=0.06
        )
    ),
    SimConfig(
        disturbances=Disturbances(
            gusts=(
                Gust(0.05, (2.0, 1.0, 0.0), "one_minus_cos", 0.1),
                Gust(0.1, (0.0, -1.0, 0.5), "ramp", 0.05),
            ),
            pushes=(Push(0.02, 0.05, (1.0, 0.0, -2.0), (0.01, -0.02, 0.005)),),
            payload=Payload(0.3, 0.08),
        )
    ),
    SimConfig(
        vehicle=QuadParams(mass=1.2, inertia=(0.02, 0.025, 0.04), arm_length=0.25, drag_coeff=0.1),
        disturbances=Disturbances(gusts=(Gust(0.03, (4.0, 0.0, 0.0), "step"),)),
    ),
]


def _commands(rng, n_steps, hover):
    return hover * (1.0 + 0.15 * rng.standard_normal((n_steps, 4)))


def test_batch_matches_scalar_quadrotor_step_for_step():
    n = len(CONFIGS)
    starts = np.array([[0.0, 0.0, -5.0], [1.0, 2.0, -3.0], [-1.0, 0.5, -8.0], [0.0, 0.0, -2.0]])
    batch = BatchQuadrotor(CONFIGS, starts)
    singles = [Quadrotor(c, start=tuple(s), on_ground=False) for c, s in zip(CONFIGS, starts, strict=True)]
    rng = np.random.default_rng(4)
    cmds = [_commands(rng, 200, q.hover_thrust()) for q in singles]
    worst = 0.0
    for k in range(200):
        c = np.stack([cmds[i][k] for i in range(n)], axis=1)
        batch.step(c)
        for i, q in enumerate(singles):
            q.step(cmds[i][k])
            s = q.state
            row = np.concatenate([s.p, s.v, s.q, s.w, s.rotor_thrust])
            worst = max(worst, float(np.max(np.abs(batch.s[:, i] - row))))
    assert worst < 1e-9
    # The run moved the vehicles: a comparison of states that never changed would prove nothing.
    assert np.max(np.abs(batch.s[10:13])) > 0.1
    assert batch.t == pytest.approx(singles[0].t)


def test_batch_measurements_match_with_noise():
    noisy = [
        SimConfig(
            sensors=SensorNoise(
                accel=0.1,
                gyro=0.01,
                position=0.003,
                velocity=0.02,
                rotor_speed=2.0,
                accel_bias=(0.1, 0.0, -0.1),
            ),
            seed=s,
        )
        for s in (1, 2, 3)
    ]
    starts = np.array([[0.0, 0.0, -5.0]] * 3)
    batch = BatchQuadrotor(noisy, starts)
    singles = [Quadrotor(c, start=(0.0, 0.0, -5.0), on_ground=False) for c in noisy]
    hover = singles[0].hover_thrust()
    cmd = np.array([hover * 1.02, hover * 0.99, hover, hover])
    for _ in range(1100):  # crosses a noise block boundary (1024 samples)
        mb = batch.measure()
        for i, q in enumerate(singles):
            m = q.measure()
            for f in ("p", "v", "q", "gyro", "accel", "rotor_speed"):
                np.testing.assert_allclose(getattr(mb, f)[i], getattr(m, f), rtol=0, atol=1e-9)
            q.step(cmd)
        batch.step(np.repeat(cmd[:, None], 3, axis=1))
    assert not np.allclose(mb.accel[0], mb.accel[1])  # different seeds give different noise


def test_inactive_vehicles_are_frozen_and_nan_is_refused():
    batch = BatchQuadrotor([SimConfig(), SimConfig()], np.array([[0.0, 0.0, -5.0], [0.0, 0.0, -5.0]]))
    s0 = batch.s.copy()
    cmd = np.full((4, 2), 5.0)
    cmd[:, 1] = np.nan
    batch.step(cmd, active=np.array([True, False]))
    assert np.array_equal(batch.s[:, 1], s0[:, 1]) and not np.array_equal(batch.s[:, 0], s0[:, 0])
    with pytest.raises(ValueError, match="vehicle 1 contains NaN"):
        batch.step(cmd)


def test_ground_contact_and_collisions_match():
    world = World(
        np.array([-10.0, -10.0, -10.0]),
        np.array([10.0, 10.0, 0.0]),
        (Cylinder(np.array([2.0, 0.0]), 0.5, -10.0, 0.0),),
    )
    cfg = SimConfig()
    batch = BatchQuadrotor([cfg, cfg], np.array([[0.0, 0.0, -0.3], [0.0, 0.0, -5.0]]), worlds=[None, world])
    low = Quadrotor(cfg, start=(0.0, 0.0, -0.3), on_ground=False)
    near = Quadrotor(cfg, start=(0.0, 0.0, -5.0), world=world, on_ground=False)
    near.set_state(p=[0.0, 0.0, -5.0], v=[3.0, 0.0, 0.0], rotor_thrust=[near.hover_thrust()] * 4)
    batch.s[3, 1] = 3.0
    drop = [1.0] * 4  # falls onto the ground (vehicle 0)
    hov = [near.hover_thrust()] * 4
    for _ in range(800):
        low.step(drop)
        near.step(hov)
        batch.step(np.array([drop, hov]).T)
    assert low.landed and bool(batch.on_ground[0])
    np.testing.assert_allclose(
        batch.s[:, 0],
        np.concatenate([low.state.p, low.state.v, low.state.q, low.state.w, low.state.rotor_thrust]),
        atol=1e-9,
    )
    assert near.collisions and batch.collisions[1]  # flew into the cylinder
    assert batch.collisions[1][0].t == near.collisions[0].t
    assert batch.min_distance[1] == pytest.approx(near.min_distance, abs=1e-12)
    assert math.isinf(batch.min_distance[0])
    np.testing.assert_allclose(
        batch.s[:, 1],
        np.concatenate([near.state.p, near.state.v, near.state.q, near.state.w, near.state.rotor_thrust]),
        atol=1e-9,
    )


def test_batch_mixer_matches_scalar_mixer():
    rng = np.random.default_rng(0)
    cfg = SimConfig()
    mixer = Mixer(cfg.vehicle)
    n = 500
    torque = rng.uniform(-1.2, 1.2, (n, 3)) * rng.choice([0.05, 0.3, 1.0], (n, 1))
    thrust = rng.uniform(-0.1, 1.1, n)
    got = BatchMixer([cfg] * n).from_normalized(torque, thrust)
    want = np.array([mixer.from_normalized(torque[i], thrust[i]) for i in range(n)]).T
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    assert np.any(got == 0.0) and np.any(got == cfg.vehicle.rotor_thrust_max)  # saturation was exercised


def test_mismatched_rates_are_refused():
    with pytest.raises(ValueError, match="same rate_hz"):
        BatchQuadrotor([SimConfig(), SimConfig(rate_hz=500.0)], np.zeros((2, 3)))
