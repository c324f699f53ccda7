"""The sea water's index (Quan and Fry's equation) against IAPWS's formulation for pure water,
written here from its release, and against the handbook's value."""

import numpy as np
import pytest

from vservo_cli.core import seawater
from vservo_cli.core.errors import VservoError


def water_density(t):
    """Pure water's density (kg/m³) at 101 325 Pa, Tanaka et al. 2001 (t in °C)."""
    a1, a2, a3, a4, a5 = -3.983035, 301.797, 522528.9, 69.34881, 999.974950
    return a5 * (1 - (t + a1) ** 2 * (t + a2) / (a3 * (t + a4)))


def iapws_index(t, vacuum_nm):
    """IAPWS R9-97: pure water's index relative to vacuum from its density, temperature and the
    vacuum wavelength, by its Lorentz-Lorenz form."""
    a = (0.244257733, 9.74634476e-3, -3.73234996e-3, 2.68678472e-4, 1.58920570e-3, 2.45934259e-3,
         0.900704920, -1.66626219e-2)  # fmt: skip
    uv, ir = 0.2292020, 5.432937
    T, rho, lam = (t + 273.15) / 273.15, water_density(t) / 1000, vacuum_nm / 589.0
    A = rho * (a[0] + a[1] * rho + a[2] * T + a[3] * lam**2 * T + a[4] / lam**2 + a[5] / (lam**2 - uv**2)
               + a[6] / (lam**2 - ir**2) + a[7] * rho**2)  # fmt: skip
    return np.sqrt((2 * A + 1) / (1 - A))


def air_index(nm):
    """Standard air's index (Ciddor 1996), for the index relative to air the equation gives."""
    s2 = (1e3 / nm) ** 2
    return 1 + 1e-8 * (5792105 / (238.0185 - s2) + 167917 / (57.362 - s2))


def test_fresh_water_agrees_with_iapws_over_the_range():
    """0–30 °C, 400–700 nm (air wavelengths): within 5e-5 of IAPWS's index taken relative to air —
    a tenth of what 0.5 °C moves it."""
    t, nm = np.meshgrid(np.linspace(0, 30, 16), np.linspace(400, 700, 16))
    reference = iapws_index(t, nm * air_index(nm)) / air_index(nm)
    got = np.vectorize(seawater.index)(0.0, t, nm)
    assert np.abs(got - reference).max() < 5e-5


def test_the_handbook_value_and_what_salt_and_warmth_do():
    """Pure water at 20 °C, the sodium D line: 1.33299; 35 ‰ of salt adds about 0.0064, warming by
    5 °C takes away about 4e-4 (IAPWS's own slope, written here, says the same within 5 %)."""
    assert seawater.index(0.0, 20.0, 589.3) == pytest.approx(1.33299, abs=2e-5)
    assert seawater.index(35.0, 20.0, 589.3) - seawater.index(0.0, 20.0, 589.3) == pytest.approx(0.0064, abs=1e-4)
    warming = seawater.index(0.0, 20.0, 589.3) - seawater.index(0.0, 15.0, 589.3)
    reference = (iapws_index(20.0, 589.3 * air_index(589.3)) - iapws_index(15.0, 589.3 * air_index(589.3))) / air_index(589.3)
    assert warming == pytest.approx(reference, rel=0.05) and -5e-4 < warming < -3e-4


@pytest.mark.parametrize(
    ("salinity", "temperature", "wavelength", "name"),
    [(36.0, 10.0, 550.0, "salinity 36 ‰"), (20.0, -1.0, 550.0, "temperature -1 °C"), (20.0, 10.0, 900.0, "wavelength 900 nm")],
)
def test_outside_the_equation_s_range_is_refused(salinity, temperature, wavelength, name):
    with pytest.raises(VservoError, match=name):
        seawater.index(salinity, temperature, wavelength)
