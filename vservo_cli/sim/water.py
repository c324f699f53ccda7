"""Water in the image (the truth's): what the medium does to the light between the scene and the port.

A scene point at range r seen through water of beam attenuation c keeps e^(−c r) of its radiance, and
the water between adds the light it scatters back, growing to the veil B∞ far away (the simple
model of underwater image formation: Jaffe 1990, McGlamery 1980; Schechner & Karpel 2005):

    I(x) = L(x) J(x) e^(−c r) + B∞ (1 − e^(−c r))

J is the image in air, L the lamp's light across the image (falling to 1 − ``lighting`` at the
corners), r the target's range for the target and twice it for the scene behind; forward scattering
blurs by σ = ``blur`` pixels a metre of range (one σ, the target's), and marine snow adds
``snow`` lit particles a frame, drifting from frame to frame, near the camera (unblurred, unattenuated).
Grey levels are 8-bit; ranges in metres.
"""

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

SCENE_RANGE = 2.0  # the scene behind the target, in target ranges


@dataclass(frozen=True)
class Water:
    """The medium's effect on the image: beam attenuation (1/m), the backscatter veil far away
    (grey level), forward-scatter blur (σ in px a metre of range), marine snow (particles a
    frame), the lamp's fall-off at the image's corners (fraction of its light), the snow's seed."""

    attenuation: float = 0.0
    backscatter: float = 0.0
    blur: float = 0.0
    snow: int = 0
    lighting: float = 0.0
    seed: int = 0


# Beam attenuation of ocean, coastal and harbour water (Jerlov's types: about 0.05–0.2, 0.3–1 and
# 1–3 per metre in the green); veils and snow as a lit ROV camera sees them.
PRESETS = {
    "clear": Water(attenuation=0.15, backscatter=20.0, blur=0.2, snow=0, lighting=0.2),
    "coastal": Water(attenuation=0.5, backscatter=55.0, blur=0.6, snow=15, lighting=0.35),
    "turbid": Water(attenuation=1.2, backscatter=90.0, blur=1.2, snow=60, lighting=0.5),
}


def through_water(image: np.ndarray, water: Water, target_range: float, near: np.ndarray, frame: int) -> np.ndarray:
    """The float image ``image`` (the scene in air; ``near`` how much of each pixel the target covers,
    0 to 1) as seen through ``water`` in frame ``frame``."""
    import cv2

    H, W = image.shape
    far_keep, near_keep = np.exp(-water.attenuation * SCENE_RANGE * target_range), np.exp(-water.attenuation * target_range)
    keep = np.float32(far_keep) + np.float32(near_keep - far_keep) * near
    out = image * _light(H, W, water.lighting)
    out *= keep
    veil = np.subtract(1, keep, out=keep)  # keep is this call's own
    veil *= np.float32(water.backscatter)
    out += veil
    sigma = water.blur * target_range
    if sigma > 0:
        out = cv2.GaussianBlur(out, (0, 0), sigma)
    if water.snow:
        out += _snow(H, W, water.snow, water.seed, frame)
    return out


@lru_cache(maxsize=8)
def _light(H: int, W: int, falloff: float) -> np.ndarray:
    """The lamp's light across the image: 1 at the centre, 1 − falloff at the corners, quadratic."""
    y, x = np.mgrid[0:H, 0:W].astype(np.float32)
    rho2 = ((x - (W - 1) / 2) ** 2 + (y - (H - 1) / 2) ** 2) / (((W - 1) / 2) ** 2 + ((H - 1) / 2) ** 2)
    return (1 - falloff * rho2).astype(np.float32)


def snow_particles(H: int, W: int, count: int, seed: int, frame: int) -> np.ndarray:
    """Each particle's (u, v, radius px, brightness) in frame ``frame``: drawn once from ``seed``,
    each drifting at its own speed (sinking a little, carried by the current), wrapping round the image."""
    rng = np.random.default_rng([seed, 0x5E0])
    start = rng.uniform([0, 0], [W, H], (count, 2))
    drift = rng.normal([0.6, 1.2], [1.5, 0.8], (count, 2))  # px a frame
    size = rng.uniform(0.6, 2.5, count)
    bright = rng.uniform(50.0, 160.0, count)
    uv = np.mod(start + frame * drift, [W, H])
    return np.column_stack([uv, size, bright])


def _snow(H: int, W: int, count: int, seed: int, frame: int) -> np.ndarray:
    """The particles of a frame as Gaussian spots of their radius (σ) and peak brightness, each over
    the pixels within 3σ of it: the outer product of its two one-dimensional profiles, as a Gaussian
    separates (all the profiles computed at once, the spots added in turn)."""
    out = np.zeros((H, W), np.float32)
    p = snow_particles(H, W, count, seed, frame)
    if not len(p):
        return out
    u, v, s, b = p.T
    reach = np.ceil(3 * s).astype(int)
    x0, x1 = np.maximum(u.astype(int) - reach, 0), np.minimum(u.astype(int) + reach + 2, W)
    y0, y1 = np.maximum(v.astype(int) - reach, 0), np.minimum(v.astype(int) + reach + 2, H)
    span = np.arange(2 * reach.max() + 2)
    across = np.exp(-(((x0[:, None] + span) - u[:, None]) ** 2) / (2 * s * s)[:, None])
    down = b[:, None] * np.exp(-(((y0[:, None] + span) - v[:, None]) ** 2) / (2 * s * s)[:, None])
    for k in np.flatnonzero((x1 > x0) & (y1 > y0)):
        w, h = x1[k] - x0[k], y1[k] - y0[k]
        out[y0[k] : y1[k], x0[k] : x1[k]] += np.outer(down[k, :h], across[k, :w]).astype(np.float32)
    return out
