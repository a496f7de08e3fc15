import numpy as np
import pytest

from synth.water import COASTAL, OPEN_OCEAN, WATER_TYPES, Optics, WaterParams, parse_water, random_water


@pytest.mark.parametrize("wt", WATER_TYPES)
def test_direct_transmission_decreases_monotonically_with_range(wt):
    o = Optics(WaterParams(jerlov=wt), camera_z=0.0)
    r = np.linspace(0, 60, 241)
    T = o.transmission(r)
    assert T.shape == (241, 3)
    assert np.allclose(T[0], 1.0)
    assert np.all(np.diff(T, axis=0) < 0), "each channel must strictly decrease with range"
    # also with depth below the surface (downwelling path)
    Td = o.transmission(r, depth_m=10.0)
    assert np.all(np.diff(Td, axis=0) < 0)
    assert np.all(Td <= T + 1e-12)


@pytest.mark.parametrize("wt", OPEN_OCEAN)
def test_red_attenuates_fastest_in_open_ocean(wt):
    o = Optics(WaterParams(jerlov=wt))
    for z in (0.5, 2.0, 5.0, 10.0, 30.0):
        bd = o.beta_d(z)
        assert bd[0] > bd[1] and bd[0] > bd[2], (wt, z, bd)
        T = o.transmission(z)
        assert T[0] < T[1] and T[0] < T[2]


def test_blue_attenuates_more_than_green_in_turbid_coastal_water():
    o = Optics(WaterParams(jerlov="9C"))
    bd = o.beta_d(5.0)
    assert bd[2] > bd[1]


def test_wideband_coefficients_are_range_dependent_and_backscatter_differs():
    o = Optics(WaterParams(jerlov="IB"))
    # Akkaynak & Treibitz: beta_D decreases with range (the spectrum narrows) and beta_B != beta_D
    assert np.all(o.beta_d(1.0) > o.beta_d(20.0))
    assert not np.allclose(o.beta_b(5.0), o.beta_d(5.0), rtol=0.02)
    B = o.backscatter(np.linspace(0, 50, 100))
    assert np.all(np.diff(B, axis=0) > 0)
    assert np.all(B[-1] < o.b_inf + 1e-9)


def test_lookup_tables_match_direct_integration():
    o = Optics(WaterParams(jerlov="II", attenuation_scale=1.5))
    rng = np.random.default_rng(0)
    z = rng.uniform(0, 40, (8, 9)).astype(np.float32)
    d = rng.uniform(0, 30, (8, 9)).astype(np.float32)
    lut = o.direct_map(d, z)
    exact = o.transmission(z, d)
    assert np.allclose(lut, exact, rtol=0.03, atol=2e-3)
    assert np.allclose(o.backscatter_map(z), o.backscatter(z), rtol=0.03, atol=1e-3)


def test_parse_water_and_randomisation():
    assert parse_water("jerlov:II") == {"jerlov": "II"}
    assert parse_water("1c,surface_z=6") == {"jerlov": "1C", "surface_z": 6.0}
    with pytest.raises(ValueError):
        parse_water("jerlov:XX")
    a = random_water(np.random.default_rng(5))
    b = random_water(np.random.default_rng(5))
    assert a == b and a.jerlov in WATER_TYPES
    assert random_water(np.random.default_rng(1), jerlov="7C").jerlov == "7C"
    assert set(COASTAL) | set(OPEN_OCEAN) == set(WATER_TYPES)
