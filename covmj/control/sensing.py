"""Noisy position sensing (paper Assumption 3): uniform noise over a disc around the true position.

With ``shared=True`` (Assumption 3) there is one estimate per agent, seen identically by every observer,
so the Voronoi cells stay a partition; with ``shared=False`` every observer draws its own estimate of
every other agent (the paper's footnote 2) and cells may overlap. Docs: docs/algorithms.md "Sensing".

| argument    | unit | meaning                                             |
|-------------|------|-----------------------------------------------------|
| positions   | m    | (n, 2) true positions                               |
| rng         | -    | the simulation's ``numpy.random.Generator``         |
| amplitude   | m    | radius of the noise disc (0: exact)                 |
| shared      | -    | one estimate for all observers, or one per observer |
"""


from __future__ import annotations

import numpy as np


def disc_noise(rng: np.random.Generator, shape: tuple[int, ...], amplitude: float) -> np.ndarray:
    """Draw offsets uniform in a disc of radius ``amplitude``; returns ``shape + (2,)``."""
    if amplitude < 0:
        raise ValueError(f"amplitude: expected a number >= 0, got {amplitude}")
    radius = amplitude * np.sqrt(rng.random(shape))  # sqrt: uniform in area, not in radius
    angle = 2.0 * np.pi * rng.random(shape)
    return np.stack([radius * np.cos(angle), radius * np.sin(angle)], axis=-1)


def observe(positions: np.ndarray, rng: np.random.Generator, amplitude: float, *,
            shared: bool = True) -> np.ndarray:
    """Return noisy estimates of ``positions`` (n, 2).

    Returns (n, 2) when ``shared``; otherwise (n, n, 2), where ``[i, j]`` is observer i's estimate of
    agent j (and ``[i, i]`` its estimate of itself).
    """
    positions = np.asarray(positions, dtype=float)
    if positions.ndim != 2 or positions.shape[1] != 2:
        raise ValueError(f"positions: expected shape (n, 2), got {positions.shape}")
    n = len(positions)
    if shared:
        return positions + disc_noise(rng, (n,), amplitude)
    return positions[None, :, :] + disc_noise(rng, (n, n), amplitude)
