"""Sensor models, one per module, and the registry that names them.

A sensor model is built from the map, its parameters (a :class:`~localizer.core.params.Params`
dataclass whose ``section`` is its name in the configuration), the range cap and the
ray-casting settings; it gives each particle the log-likelihood of a scan::

    model = SENSOR_MODELS[name].build(map, params, max_range=..., ray_casting=..., caster=None)
    log_w = model.log_weights(poses (N, 3), ranges (K,), angles (K,), laser_pose (3,))  # (N,)

``model.squash`` is the exponent its log-likelihoods carry (augmented MCL's per-beam average
undoes it). A model that leaves some beams out of the weights (``likelihood_field_prob``'s beam
skipping) also has ``beams_weighed``, the count of beams its last ``log_weights`` summed over,
which that average then divides by instead of the count of finite readings. Adding a model is one module here and one entry in :data:`SENSOR_MODELS`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from localizer.core.params import Params
from localizer.core.sensors.beam import BeamModel, BeamParams
from localizer.core.sensors.likelihood_field import LikelihoodFieldModel, LikelihoodFieldParams
from localizer.core.sensors.likelihood_field_prob import LikelihoodFieldProbModel, LikelihoodFieldProbParams


class SensorModel(Protocol):
    """What the filter asks of a sensor model."""

    squash: float

    def log_weights(
        self, poses: np.ndarray, ranges: np.ndarray, angles: np.ndarray, laser_pose: np.ndarray, out: np.ndarray | None = None
    ) -> np.ndarray: ...


@dataclass(frozen=True)
class SensorModelEntry:
    """A registered sensor model: its parameter class, the callable that builds it, and whether
    it casts rays (then a caster built beforehand may be given to ``build`` as ``caster``)."""

    params: type[Params]
    build: Callable[..., Any]
    casts_rays: bool = False


SENSOR_MODELS: dict[str, SensorModelEntry] = {
    "beam": SensorModelEntry(BeamParams, BeamModel, casts_rays=True),
    "likelihood_field": SensorModelEntry(LikelihoodFieldParams, LikelihoodFieldModel),
    "likelihood_field_prob": SensorModelEntry(LikelihoodFieldProbParams, LikelihoodFieldProbModel),
}
