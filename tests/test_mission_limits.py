"""The loader's stated limits, in-process: what is accepted next to what is refused (the CLI corpus is
tests/test_bad_inputs.py)."""

import codecs

import pytest
from conftest import GOOD_MISSION as GOOD

from spgc_drone.mission import MissionError, load_mission
from spgc_drone.mission.limits import log_dir_problem, url_ok


def load(tmp_path, text: str | bytes):
    p = tmp_path / "m.yaml"
    p.write_bytes(text if isinstance(text, bytes) else text.encode())
    return load_mission(p)


def test_yaml_12_floats_are_numbers(tmp_path):
    m = load(tmp_path, GOOD.replace("eps: 0.05", "eps: 5e-2") + "limits: {v_max: 1E0, a_max: 2e+0}\n")
    assert m.eps_lo.tolist() == [0.05] * 3
    assert (m.limits.v_max, m.limits.a_max) == (1.0, 2.0)
    assert load(tmp_path, GOOD + "seed: 10\n").seed == 10  # integers stay integers
    with pytest.raises(MissionError, match="seed: expected an integer, found 1e3"):
        load(tmp_path, GOOD + "seed: 1e3\n")


def test_byte_order_marks_are_read(tmp_path):
    for bom, enc in ((codecs.BOM_UTF8, "utf-8"), (b"", "utf-16"), (b"", "utf-32")):
        m = load(tmp_path, bom + GOOD.encode(enc))
        assert m.goal.tolist() == [8.0, 8.0, -2.0]


def test_d_q_set_with_the_vehicle_radius_is_accepted(tmp_path):
    m = load(tmp_path, GOOD + "d_q: 0.3\nsim: {vehicle: {radius: 0.3}}\n")
    assert m.d_q == 0.3 == m.sim.vehicle.radius
    assert load(tmp_path, GOOD + "sim: {vehicle: {radius: 0.3}}\n").d_q == 0.3  # d_q defaults to the radius
    with pytest.raises(MissionError, match=r"d_q: expected the vehicle's radius sim.vehicle.radius = 0.27 m"):
        load(tmp_path, GOOD + "d_q: 0.2\n")


@pytest.mark.parametrize("url", ["udpin://0.0.0.0:14540", "udpout://127.0.0.1:14580", "udp:127.0.0.1:14550",
                                 "tcp:127.0.0.1:5760", "tcpin:0.0.0.0:5760", "/dev/ttyUSB0", "COM3"])
def test_mavlink_urls_the_link_opens_are_accepted(tmp_path, url):
    assert url_ok(url)
    assert load(tmp_path, GOOD + f"connection: {{url: '{url}'}}\n").connection.url == url


@pytest.mark.parametrize("url", ["banana://x", "udpin://0.0.0.0:70000", "udpin://0.0.0.0", "tcp://host:1",
                                 "serial:///dev/ttyUSB0:57600", ""])
def test_other_urls_are_refused(tmp_path, url):
    assert not url_ok(url)
    with pytest.raises(MissionError, match="connection.url: expected a MAVLink URL"):
        load(tmp_path, GOOD + f"connection: {{url: '{url}'}}\n")


def test_plant_values_the_simulator_divides_by_must_be_positive(tmp_path):
    for key in ("mass_scale: 0", "inertia_scale: -1", "motor_efficiency: 0"):
        with pytest.raises(MissionError, match=f"sim.disturbances.{key.split(':')[0]}: expected a positive"):
            load(tmp_path, GOOD + f"sim: {{disturbances: {{{key}}}}}\n")
    with pytest.raises(MissionError, match=r"sim.vehicle.inertia\[1\]: expected a positive number, found 0"):
        load(tmp_path, GOOD + "sim: {vehicle: {inertia: [0.03, 0, 0.05]}}\n")


def test_log_dir_problems_are_named(tmp_path):
    assert log_dir_problem(str(tmp_path / "new" / "logs")) is None
    assert (tmp_path / "new" / "logs").is_dir()
    (tmp_path / "f").write_text("")
    assert "found a file" in log_dir_problem(str(tmp_path / "f"))
    assert "(Not a directory)" in log_dir_problem(str(tmp_path / "f" / "sub"))
    msg = log_dir_problem(str(tmp_path), need_bytes=1e18)
    assert msg.startswith("expected 1000000000000 MB free for this flight's log, found")
