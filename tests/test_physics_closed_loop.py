"""A plain PD cascade flying the plant through the mixer: signs agree end to end, runs are reproducible."""

import numpy as np

from sim.params import Disturbances, SensorNoise, SimConfig
from sim.physics import Mixer, Quadrotor
from sim.physics.reference import rotation

NOISE = SensorNoise(accel=0.1, gyro=0.005, position=0.002, velocity=0.01)


def fly(cfg: SimConfig, target=(0.0, 0.0, -5.0), start=(0.3, -0.2, -4.8), seconds=4.0) -> tuple:
    q = Quadrotor(cfg, start=start, on_ground=False)
    mix = Mixer(cfg.vehicle)
    m, J, g = 1.5, np.array(cfg.vehicle.inertia), 9.81  # the controller's nominal model
    target = np.array(target)
    track = []
    for _ in range(int(seconds / q.dt)):
        s = q.measure()
        a_des = -4.0 * (s.p - target) - 3.0 * s.v
        f = m * (a_des - [0.0, 0.0, g])  # thrust vector (world); thrust acts along -b3
        R = rotation(s.q)
        b3, b3_des = R[:, 2], -f / np.linalg.norm(f)
        e = R.T @ np.cross(b3, b3_des)  # body axis that turns b3 toward b3_des
        tau = J * (150.0 * e - 25.0 * s.gyro)
        q.step(mix.from_wrench(tau, float(np.linalg.norm(f))))
        track.append(q.state.p.copy())
    return np.array(track), q


def test_pd_hover_converges_with_noise_and_mixer():
    track, q = fly(SimConfig(sensors=NOISE, seed=1))
    err = np.abs(track[-1000:] - [0.0, 0.0, -5.0]).max()
    assert err < 0.02
    assert q.collisions == [] and not q.on_ground


def test_same_seed_gives_the_same_flight_bit_for_bit():
    a, _ = fly(SimConfig(sensors=NOISE, seed=5), seconds=1.0)
    b, _ = fly(SimConfig(sensors=NOISE, seed=5), seconds=1.0)
    c, _ = fly(SimConfig(sensors=NOISE, seed=6), seconds=1.0)
    np.testing.assert_array_equal(a, b)
    assert np.abs(a - c).max() > 0.0


def test_hidden_mass_change_shows_as_a_steady_droop_the_plant_does_not_hide():
    # the PD cascade uses the nominal mass: a 20 % heavier plant settles where kp e = 0.2 g
    track, _ = fly(SimConfig(disturbances=Disturbances(mass_scale=1.2)), start=(0.0, 0.0, -5.0), seconds=4.0)
    droop = track[-1, 2] - (-5.0)
    expected = (1.2 - 1.0) * 9.81 / 4.0
    assert abs(droop - expected) < 0.005
