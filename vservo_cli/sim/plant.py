"""The kinematic plant: an uninstrumented arm integrating commanded joint velocities, and the head.

The arm applies each joint's command with its own velocity-gain error, a dead band, saturation, a
first-order lag or a pure delay, and noise; a joint at its limit stops there and says so. Its q is
the "robot odometry" that measures the achieved displacement; the controller never reads it. The
head integrates its rates exactly and reports its angles (it has odometry, as in the paper).
"""

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from vservo_cli import kernels


@dataclass(frozen=True)
class ActuatorModel:
    """Imperfections of the arm's actuators; a scalar applies to every joint."""

    gain_error: float = 0.0  # σ of the per-joint velocity gain error (drawn once, with the seed)
    dead_band: float = 0.0  # commands smaller than this (rad/s or m/s) do nothing
    saturation: float = np.inf  # largest speed
    lag: float = 0.0  # first-order time constant, s
    delay_steps: int = 0  # pure delay of the command, in control periods
    noise: float = 0.0  # σ of a random velocity added each step


@dataclass
class ArmPlant:
    """Integrates q̇ with the actuators' imperfections within the joint limits."""

    q: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    model: ActuatorModel = field(default_factory=ActuatorModel)
    seed: int = 0
    gains: np.ndarray | None = None  # each joint's velocity gain; None: drawn with σ = gain_error

    def __post_init__(self):
        self.q = np.asarray(self.q, dtype=float).copy()
        self.lower = np.ascontiguousarray(self.lower, dtype=float)
        self.upper = np.ascontiguousarray(self.upper, dtype=float)
        self.rng = np.random.default_rng(self.seed)
        drawn = 1.0 + self.model.gain_error * self.rng.standard_normal(len(self.q))  # drawn either way:
        self.gains = (
            drawn if self.gains is None else np.ascontiguousarray(self.gains, dtype=float)
        )  # same noise
        self.applied = np.zeros(len(self.q))  # (updated in place by the compiled step)
        self.queue = deque([np.zeros(len(self.q))] * self.model.delay_steps)
        self.at_limit = np.zeros(len(self.q), dtype=bool)

    def step(self, qdot: np.ndarray, dt: float) -> np.ndarray:
        """Apply a command for one period; returns the new q."""
        m = self.model
        self.queue.append(np.asarray(qdot, dtype=float))
        cmd = self.queue.popleft()
        noise = m.noise * self.rng.standard_normal(len(self.q)) if m.noise else None
        alpha = 1.0 - math.exp(-dt / m.lag) if m.lag > 0 else 0.0
        step = kernels.arm_step(
            cmd, self.gains, m.dead_band, m.saturation, alpha, noise, dt, self.q, self.lower, self.upper, self.applied
        )
        self.q, self.applied, self.at_limit = step
        return self.q


@dataclass
class HeadPlant:
    """The pan/tilt head: integrates its rates within its range, and knows its angles."""

    pan: float = 0.0
    tilt: float = 0.0
    limit: float = 2.5
    rate_limit: float = 1.0

    def step(self, rates: np.ndarray, dt: float) -> tuple[float, float]:
        r, lim = self.rate_limit, self.limit
        pan_rate, tilt_rate = np.asarray(rates, dtype=float).tolist()
        pan_rate, tilt_rate = min(max(pan_rate, -r), r), min(max(tilt_rate, -r), r)
        self.pan = min(max(self.pan + pan_rate * dt, -lim), lim)
        self.tilt = min(max(self.tilt + tilt_rate * dt, -lim), lim)
        return self.pan, self.tilt
