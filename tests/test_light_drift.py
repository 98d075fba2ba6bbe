"""The seeded irradiance drift (twin.light.drift)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from twin.config.schema import LightConfig
from twin.light.drift import IrradianceDrift, drift_multiplier
from twin.light.irradiance import spectral_irradiance

NOON = LightConfig(time="2023-03-20T12:05:00+08:00")


def test_drift_zero_amplitude_is_exactly_one() -> None:
    t = np.linspace(0.0, 3600.0, 1001)
    d = IrradianceDrift(0.0, 120.0, seed=5)
    assert np.all(d(t) == 1.0)
    assert drift_multiplier(LightConfig(), 17.0, seed=3) == 1.0
    irr = spectral_irradiance(NOON)
    np.testing.assert_array_equal(irr.scaled(d(12.0)).direct_normal, irr.direct_normal)


def test_drift_is_seeded_smooth_and_bounded() -> None:
    cfg = replace(LightConfig(), drift_amplitude=0.3, drift_period_s=120.0)
    t = np.linspace(0.0, 1200.0, 12001)
    a = drift_multiplier(cfg, t, seed=11)
    b = drift_multiplier(cfg, t, seed=11)
    c = drift_multiplier(cfg, t, seed=12)
    assert isinstance(a, np.ndarray)
    assert a.tobytes() == b.tobytes()
    assert not np.allclose(a, c)
    assert np.all((a >= 0.7) & (a <= 1.3))
    assert a.max() - a.min() > 0.2  # it does move
    # smooth: |dm/dt| ≤ A·2π/P·Σ w_k φ^k / Σ w_k
    golden = (1 + 5**0.5) / 2
    bound = 0.3 * 2 * np.pi / 120.0 * (1 + 0.5 * golden + 0.25 * golden**2) / 1.75
    assert np.max(np.abs(np.diff(a) / np.diff(t))) <= bound * 1.001
    assert isinstance(drift_multiplier(cfg, 3.0, seed=11), float)


def test_drift_rejects_bad_parameters() -> None:
    with pytest.raises(ValueError, match="amplitude"):
        IrradianceDrift(1.0, 120.0, 0)
    with pytest.raises(ValueError, match="period_s"):
        IrradianceDrift(0.1, 0.0, 0)
    with pytest.raises(ValueError, match="seed"):
        IrradianceDrift(0.1, 10.0, -1)
    with pytest.raises(ValueError, match="finite"):
        IrradianceDrift(0.1, 10.0, 0)(np.nan)
