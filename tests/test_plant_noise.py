"""Measurement noise: seeded, Gaussian with the given sigma, a function of time only."""

from __future__ import annotations

import math

import numpy as np
import pytest

from plant_fmu.model import EhssPlant
from plant_fmu.noise import gaussian
from plant_fmu.slave import EhssPlantSlave

TIMES = [k * 1e-3 for k in range(20000)]


def test_noise_is_standard_normal() -> None:
    samples = np.array([gaussian(7, 0, t) for t in TIMES])
    assert abs(samples.mean()) < 0.03 and abs(samples.std() - 1.0) < 0.03
    assert abs(np.corrcoef(samples[:-1], samples[1:])[0, 1]) < 0.03  # white


def test_same_seed_same_noise_other_seed_or_channel_other_noise() -> None:
    a = [gaussian(1, 0, t) for t in TIMES[:100]]
    assert a == [gaussian(1, 0, t) for t in TIMES[:100]]
    assert a != [gaussian(2, 0, t) for t in TIMES[:100]]
    assert a != [gaussian(1, 1, t) for t in TIMES[:100]]


def test_plant_measurement_adds_noise_of_the_given_sigma_only_when_asked() -> None:
    quiet = EhssPlant()
    assert quiet.measurement(0.5) == (quiet.theta, quiet.p_L)
    noisy = EhssPlant(theta_noise=1e-4, p_L_noise=1e4, noise_seed=3)
    readings = np.array([noisy.measurement(t) for t in TIMES])
    assert abs(np.std(readings[:, 0]) / 1e-4 - 1) < 0.03
    assert abs(np.std(readings[:, 1]) / 1e4 - 1) < 0.03


@pytest.mark.parametrize(
    "noise",
    [{}, {"theta_noise": 1e-5}, {"p_L_noise": 1e4}, {"theta_noise": 1e-5, "p_L_noise": 1e4}],
)
def test_the_slave_publishes_what_the_measurement_reads(noise: dict[str, float]) -> None:
    """The slave's publish skips ``measurement`` when neither noise is on: its outputs are the
    measurement's bit for bit with either noise alone, both or none."""
    slave = EhssPlantSlave(instance_name="p", resources="/tmp", visible=False, logger=None)
    slave.setup_experiment(0.0, None, None)
    slave.enter_initialization_mode()
    for name, value in noise.items():
        setattr(slave, name, value)
    slave.exit_initialization_mode()
    for k in range(20):
        slave.u = 2.0 * math.sin(0.3 * k)
        assert slave.do_step(k * 1e-3, 1e-3)
        expected = slave.core.measurement(slave.current_time)
        assert (slave.theta, slave.p_L) == expected
        assert (slave.theta != slave.core.theta) == ("theta_noise" in noise)
        assert (slave.p_L != slave.core.p_L) == ("p_L_noise" in noise)
