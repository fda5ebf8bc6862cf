"""Sensors: noise statistics for a seed, determinism, biases, rotor speeds, specific force."""

import math

import numpy as np

from sim.params import SensorNoise, SimConfig
from sim.physics import Quadrotor
from sim.physics.sensors import Sensors

NOISE = SensorNoise(accel=0.1, gyro=0.005, position=0.002, velocity=0.01,
                    accel_bias=(0.05, -0.02, 0.0), gyro_bias=(0.0, 0.001, 0.0), rotor_speed=2.0)


def hovering(seed: int, noise: SensorNoise = NOISE) -> Quadrotor:
    return Quadrotor(SimConfig(sensors=noise, seed=seed), start=(1.0, 2.0, -3.0), on_ground=False)


def samples(q: Quadrotor, n: int):
    ms = [q.measure() for _ in range(n)]
    return {k: np.array([getattr(m, k) for m in ms]) for k in ("p", "v", "gyro", "accel", "rotor_speed")}


def test_noise_statistics_match_the_configuration():
    q = hovering(seed=7)
    n = 4000
    s = samples(q, n)
    se = 4.0 / math.sqrt(n)  # 4 standard errors, relative
    checks = [("p", [1.0, 2.0, -3.0], 0.002, (0, 0, 0)), ("v", [0, 0, 0], 0.01, (0, 0, 0)),
              ("gyro", [0, 0, 0], 0.005, NOISE.gyro_bias), ("accel", [0, 0, -9.81], 0.1, NOISE.accel_bias)]
    for key, truth, sigma, bias in checks:
        err = s[key] - np.array(truth)
        np.testing.assert_allclose(err.mean(axis=0), bias, atol=4 * sigma / math.sqrt(n))
        np.testing.assert_allclose(err.std(axis=0), sigma, rtol=se * 0.75)
    # channels are independent
    c = np.corrcoef(s["accel"][:, 0], s["gyro"][:, 0])[0, 1]
    assert abs(c) < 4 / math.sqrt(n)
    omega = math.sqrt(q.state.rotor_thrust[0] / q.params.thrust_coeff)
    np.testing.assert_allclose(s["rotor_speed"].mean(axis=0), omega, atol=4 * 2.0 / math.sqrt(n))


def test_same_seed_same_readings_other_seed_different():
    a, b, c = hovering(3), hovering(3), hovering(4)
    for _ in range(50):
        ma, mb, mc = a.measure(), b.measure(), c.measure()
    np.testing.assert_array_equal(ma.accel, mb.accel)
    np.testing.assert_array_equal(ma.p, mb.p)
    assert not np.array_equal(ma.accel, mc.accel)


def test_block_draws_equal_one_draw_per_sample():
    sens = Sensors(NOISE, seed=11, thrust_coeff=8e-6)
    rng = np.random.default_rng(11)
    for _ in range(1500):  # crosses a block boundary
        m = sens.measure(0.0, (0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0, 2, 2, 2, 2), (0, 0, 9.81), 9.81)
        z = rng.standard_normal(16)
    np.testing.assert_allclose(m.p, NOISE.position * z[0:3])
    np.testing.assert_allclose(m.accel, np.array(NOISE.accel_bias) + NOISE.accel * z[9:12])


def test_noiseless_readings_are_exact_and_rotor_speed_is_sqrt_T_over_k():
    q = hovering(0, SensorNoise())
    m = q.measure()
    np.testing.assert_array_equal(m.p, [1.0, 2.0, -3.0])
    np.testing.assert_array_equal(m.q, [1.0, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(m.rotor_speed, math.sqrt(1.5 * 9.81 / 4 / q.params.thrust_coeff))


def test_specific_force_is_rotated_into_the_body():
    # rolled 90 degrees (right wing down), at rest in free fall: gravity reaction is zero; at rest on a
    # virtual support, f = R^T (0 - g): body y points down, so f_body = (0, -g, 0)
    sens = Sensors(SensorNoise(), 0, 8e-6)
    c = math.cos(math.pi / 4)
    m = sens.measure(0.0, (0, 0, 0, 0, 0, 0, c, c, 0, 0, 0, 0, 0, 0, 0, 0, 0), (0, 0, 0), 9.81)
    np.testing.assert_allclose(m.accel, [0.0, -9.81, 0.0], atol=1e-12)


def test_specific_force_matches_R_transpose_for_any_attitude():
    from sim.physics.reference import rotation

    rng = np.random.default_rng(0)
    sens = Sensors(SensorNoise(), 0, 8e-6)
    for _ in range(20):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        a = rng.normal(size=3) * 5
        m = sens.measure(0.0, (0,) * 6 + tuple(q) + (0,) * 7, tuple(a), 9.81)
        np.testing.assert_allclose(m.accel, rotation(q).T @ (a - [0, 0, 9.81]), atol=1e-12)


def test_position_and_velocity_biases_when_configured():
    from dataclasses import dataclass

    @dataclass(frozen=True)
    class Noise(SensorNoise):  # what SensorNoise looks like once it carries the optional fields
        position_bias: tuple = (0.1, 0.0, -0.2)
        velocity_bias: tuple = (0.0, 0.05, 0.0)

    sens = Sensors(Noise(), 0, 8e-6)
    m = sens.measure(0.0, (1, 2, 3, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0), (0, 0, 9.81), 9.81)
    np.testing.assert_allclose(m.p, [1.1, 2.0, 2.8])
    np.testing.assert_allclose(m.v, [0.0, 0.05, 0.0])


def test_measurement_arrays_are_its_floats_and_replacing_one_drops_them():
    q = hovering(seed=3)
    m = q.measure()
    f = list(m.floats)
    channels = {"p": f[0:3], "v": f[3:6], "q": f[6:10], "gyro": f[10:13], "accel": f[13:16], "rotor_speed": f[16:20]}
    assert m.p is m.p  # built once, on the first read
    for name, values in channels.items():
        assert getattr(m, name).tolist() == values
    m = q.measure()
    f = list(m.floats)
    m.gyro = np.zeros(3)  # as a stuck or failed sensor does
    assert m.floats is None  # stale: the encoder falls back to the arrays
    assert m.gyro.tolist() == [0.0, 0.0, 0.0]
    assert m.p.tolist() == f[0:3] and m.accel.tolist() == f[13:16] and m.rotor_speed.tolist() == f[16:20]
