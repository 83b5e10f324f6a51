"""The plot of a sensor-model calibration: the fitted mixture over the histogram of the data."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from localizer.eval.calibration import BeamMixture, FieldMixture, Fit
from localizer.outputs import atomic_path
from localizer.plots import plt

#: Beams whose expected ranges the beam mixture's residual density is averaged over.
CURVE_BEAMS = 4000
BINS = 200


def _beam_curves(mixture: BeamMixture, measured: np.ndarray, expected: np.ndarray, residuals: np.ndarray) -> dict[str, np.ndarray]:
    """Each weighted continuous component's density of ``measured - expected`` (per metre) at
    ``residuals``, averaged over (a sample of) the beams' expected ranges."""
    pick = np.random.default_rng(0).permutation(len(expected))[:CURVE_BEAMS]
    z_star = expected[pick][None, :]
    z = z_star + residuals[:, None]
    inside = (z >= 0) & (z < mixture.max_range)
    parts = mixture.components(np.where(inside, z, 0.0), np.broadcast_to(z_star, z.shape))
    names = {"hit": 0, "short": 1, "rand": 3}
    return {name: mixture.weights[i] * np.where(inside, parts[i], 0.0).mean(axis=1) for name, i in names.items()}


def plot_residuals(path: str | Path, fit: Fit, data: tuple[np.ndarray, ...], *, title: str) -> Path:
    """Write the histogram of the data with the fitted mixture drawn over it.

    Parameters
    ----------
    path : path
        The PNG.
    fit : Fit
        A beam fit (``data`` = measured and expected ranges, metres, shape (N,) each: the
        histogram of ``measured - expected`` over the readings below the cap, max readings
        counted in the legend) or a likelihood-field fit (``data`` = the endpoint distances,
        metres: their histogram, one bin per cell of distance, and the model's density folded
        onto ``d >= 0``, twice ``z_hit N(d; 0, sigma_hit) + z_rand / z_max``).
    title : str
    """
    mixture = fit.mixture
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5))
    if isinstance(mixture, BeamMixture):
        measured, expected = data
        below = measured < mixture.max_range
        residual = (measured - expected)[below]
        share = below.mean()  # the histogram's area: the readings below the cap
        zoom = 6 * mixture.sigma_hit
        spans = [(residual.min(), residual.max()), (-zoom, zoom)]
        label = "measured - expected range, m"
        legend = f"histogram ({below.sum()} readings; {(~below).sum()} max readings, z_max = {mixture.z_max:.3f})"
        cell = None
    else:
        assert isinstance(mixture, FieldMixture)
        (residual,) = data
        share = 1.0
        spans = [(0.0, residual.max()), (0.0, min(6 * mixture.sigma_hit, residual.max()))]
        label = "endpoint's distance to the nearest obstacle, m"
        legend = f"histogram ({len(residual)} endpoints)"
        # The field's smallest distance is half a cell: bins that wide, centred on its multiples.
        cell = float(residual[residual > 0].min())
    for ax, (low, high), scale in zip(axes, spans, ("log", "linear")):
        edges = np.linspace(low, high, BINS + 1) if cell is None else np.concatenate([[0.0], np.arange(0.5, high / cell + 1) * cell])
        counts, _ = np.histogram(residual, edges)
        density = share * counts / max(len(residual), 1) / np.diff(edges)
        ax.stairs(density, edges, fill=True, color="#c8d8ea", label=legend)
        grid = np.linspace(low, high, 600)
        if isinstance(mixture, BeamMixture):
            curves = _beam_curves(mixture, measured[below], expected[below], grid)
        else:
            parts = mixture.weights[:, None] * mixture.components(grid)
            curves = {"hit": 2 * parts[0], "rand": 2 * parts[1]}
        for name, curve in curves.items():
            ax.plot(grid, curve, lw=1, label=f"z_{name}")
        total = np.sum(list(curves.values()), axis=0)
        ax.plot(grid, total, color="black", lw=1.5, label="fitted mixture")
        ax.set_yscale(scale)
        top = 1.5 * max(density.max(), total.max())
        ax.set_ylim(1e-4 * top if scale == "log" else 0.0, top)
        ax.set_xlabel(label)
        ax.set_ylabel("density, 1/m")
    axes[1].legend(fontsize=8)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    path = Path(path)
    with atomic_path(path) as temporary:
        fig.savefig(temporary)
    plt.close(fig)
    return path
