"""The renderer's sensor noise: Gaussian of the σ asked, independent per pixel, seeded."""

import numpy as np

from tests.sequences import CAM
from vservo_cli.io.target_file import load_target
from vservo_cli.sim.render import RenderOptions, render


def noise_of(sigma: float, seed: int, scene: float = 128.0) -> np.ndarray:
    """A frame with nothing in view but the scene's grey level, less that level."""
    behind = np.eye(4)
    behind[2, 3] = -1.0  # the target behind the camera: no dot drawn
    frame = render(load_target("mire2"), CAM, behind, RenderOptions(scene=scene, noise=sigma, seed=seed))
    assert not frame.visible.any()
    return frame.image.astype(float) - scene


def test_noise_has_the_sigma_asked_and_no_correlation():
    """σ 20 on grey 128 (no saturation): the image's noise has mean 0 and standard deviation
    √(σ² + 1/12) (the rounding to grey levels adds a uniform ±0.5) within 0.5 %, a normal's
    kurtosis (3 within 0.05), and no correlation between neighbours (|r| < 0.01, the sampling
    scatter being 0.002)."""
    e = noise_of(20.0, seed=7)
    assert abs(e.mean()) < 0.1
    assert abs(e.std() / np.sqrt(400 + 1 / 12) - 1) < 0.005
    assert abs(np.mean(e**4) / e.var() ** 2 - 3) < 0.05
    for a, b in ((e[:, 1:], e[:, :-1]), (e[1:], e[:-1])):
        assert abs(np.corrcoef(a.ravel(), b.ravel())[0, 1]) < 0.01


def test_noise_is_seeded():
    """The same seed gives the same frame; another seed, or a seed beyond a C int, another one."""
    a, b = noise_of(3.0, seed=1), noise_of(3.0, seed=1)
    assert np.array_equal(a, b)
    for other in (2, 2**40):
        c = noise_of(3.0, seed=other)
        assert np.mean(a != c) > 0.5 and abs(c.std() / np.sqrt(9 + 1 / 12) - 1) < 0.02
