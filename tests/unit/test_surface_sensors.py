"""The rig's surface sensors as the plant emulates them (``[surface]``): an offset, a
gain and seeded white noise on the string-top speed and torque."""

from __future__ import annotations

import numpy as np
import pytest

from plant_emulator.config import PlantConfig
from plant_emulator.emulator import PlantEmulator
from rigkit.command_auth import WriterKeys
from rigkit.settings import from_mapping
from rigkit.telemetry import TraceSink
from rigkit.transport.channel import InMemoryChannel
from rigkit.well import default_well
from rigkit.wire import SurfaceSample


def _surface_samples(surface: dict, n: int = 400) -> np.ndarray:
    config = from_mapping(
        PlantConfig,
        {"scenario": {"omega0": 10.0}, "mwd": {"transport": "zenoh"}, "surface": surface},
    )
    out: InMemoryChannel[bytes] = InMemoryChannel()
    plant = PlantEmulator(
        config,
        default_well(),
        InMemoryChannel(),
        out,
        InMemoryChannel(),
        TraceSink("", "s"),
        keys=WriterKeys(),
    )
    rows = []
    for k in range(1, n + 1):
        plant.advance_to(k * 10_000_000)
        plant.publish_surface()
        sample = SurfaceSample.decode(out.recv())
        rows.append((sample.surface_speed, sample.surface_torque))
    return np.array(rows)


def test_the_surface_sensors_add_seeded_white_noise():
    clean = _surface_samples({})
    noisy = _surface_samples({"speed_noise_rad_s": 0.05, "torque_noise_n_m": 150.0, "seed": 3})
    again = _surface_samples({"speed_noise_rad_s": 0.05, "torque_noise_n_m": 150.0, "seed": 3})
    other = _surface_samples({"speed_noise_rad_s": 0.05, "torque_noise_n_m": 150.0, "seed": 4})
    error = noisy - clean
    assert np.std(error[:, 0]) == pytest.approx(0.05, rel=0.15)
    assert np.std(error[:, 1]) == pytest.approx(150.0, rel=0.15)
    assert abs(np.corrcoef(error[1:, 0], error[:-1, 0])[0, 1]) < 0.15  # white
    assert np.array_equal(noisy, again) and not np.array_equal(noisy, other)


def test_the_surface_sensors_offset_the_speed_and_scale_the_torque():
    clean = _surface_samples({}, 50)
    skewed = _surface_samples({"speed_bias_rad_s": 0.2, "torque_gain": 1.1}, 50)
    assert np.allclose(skewed[:, 0] - clean[:, 0], 0.2)
    assert np.allclose(skewed[:, 1], 1.1 * clean[:, 1])
