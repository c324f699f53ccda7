"""The refractive index of sea water from what a team measures: its salinity, its temperature and
the light's wavelength, by the empirical equation of X. Quan and E. S. Fry, *Empirical equation for
the index of refraction of seawater*, Applied Optics 34(18):3477–3480, 1995 (fitted to Austin and
Halikas' measurements; the index relative to air at atmospheric pressure)."""

from vservo_cli.core.errors import VservoError

SALINITY = (0.0, 35.0)  # ‰ (practical salinity units): the equation's range of validity
TEMPERATURE = (0.0, 30.0)  # °C
WAVELENGTH = (400.0, 700.0)  # nm, in air

_N = (1.31405, 1.779e-4, -1.05e-6, 1.6e-8, -2.02e-6, 15.868, 0.01155, -0.00423, -4382.0, 1.1455e6)


def quan_fry(salinity: float, temperature: float, wavelength: float) -> float:
    """n(S, T, λ) = n0 + (n1 + n2 T + n3 T²) S + n4 T² + (n5 + n6 S + n7 T)/λ + n8/λ² + n9/λ³, with S
    in ‰, T in °C and λ in nm: Quan and Fry's equation as it stands, wherever it is asked."""
    s, t, lam = salinity, temperature, wavelength
    n0, n1, n2, n3, n4, n5, n6, n7, n8, n9 = _N
    return n0 + (n1 + n2 * t + n3 * t * t) * s + n4 * t * t + (n5 + n6 * s + n7 * t) / lam + n8 / lam**2 + n9 / lam**3


def index(salinity: float, temperature: float, wavelength: float) -> float:
    """The water's index by `quan_fry`, a value outside the equation's range refused."""
    for name, value, (low, high), unit in (
        ("salinity", salinity, SALINITY, "‰"),
        ("temperature", temperature, TEMPERATURE, "°C"),
        ("wavelength", wavelength, WAVELENGTH, "nm"),
    ):
        if not low <= value <= high:
            raise VservoError(f"the water's {name} {value:g} {unit} is outside {low:g}–{high:g} {unit}, "
                              "the range of Quan and Fry's index equation")  # fmt: skip
    return quan_fry(salinity, temperature, wavelength)
