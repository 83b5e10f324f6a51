"""AMCL's ``likelihood_field_prob``: the likelihood field with beam skipping.

The likelihood field (:mod:`localizer.core.sensors.likelihood_field`, same parameters and
weights), plus AMCL's ``do_beamskip``: a beam that most particles cannot explain is left out of
every particle's weight, since it most likely hit something the map does not have (a person, a
parked cart, a moved box). A particle explains a beam when the beam's endpoint, seen from it, is
closer than ``beam_skip_distance`` to the surface of the map's obstacles, the distance the field
scores it by (and closer than ``max_dist``: an endpoint off the map explains nothing). A beam is
kept when more than ``beam_skip_threshold`` of the particles explain it. When at least
``beam_skip_error_threshold`` of the beams would be skipped, the filter is probably in the wrong
place and every beam is kept, so that the scan can still pull it away. The counts and the sum
run in rangelib's fused kernel (two passes over the particles, no N x K array).

The weight is the likelihood field's product over the kept beams (with its ``squash``), not
AMCL's ``exp`` of a sum of logs of an unnormalized Gaussian: the same up to a constant per beam.
Unlike AMCL, readings at or beyond the range cap and missing readings are not beams here, so
they do not count toward the skipped share.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from localizer.core.casters import RayCasting
from localizer.core.grid_map import Map
from localizer.core.params import failed, param
from localizer.core.sensors.likelihood_field import LikelihoodFieldModel, LikelihoodFieldParams


@dataclass(frozen=True)
class LikelihoodFieldProbParams(LikelihoodFieldParams):
    """Parameters of ``sensor_model: likelihood_field_prob``: the likelihood field's and AMCL's beam skipping (AMCL's names)."""

    section = "likelihood_field_prob"

    do_beamskip: bool = param(True, "leave out the beams most particles cannot explain (do_beamskip)")
    beam_skip_distance: float = param(0.5, "an endpoint closer than this to an obstacle explains its beam, metres (beam_skip_distance)")
    beam_skip_threshold: float = param(0.3, "a beam is kept when more than this share of particles explain it, in [0, 1] (beam_skip_threshold)")
    beam_skip_error_threshold: float = param(
        0.9, "when at least this share of beams would be skipped, none is (the filter is lost), in [0, 1] (beam_skip_error_threshold)"
    )

    def problems(self) -> list[str]:
        return super().problems() + failed(
            (math.isfinite(self.beam_skip_distance) and self.beam_skip_distance >= 0, "beam_skip_distance must be >= 0 metres and finite"),
            (0 <= self.beam_skip_threshold <= 1, "beam_skip_threshold must be in [0, 1]"),
            (0 <= self.beam_skip_error_threshold <= 1, "beam_skip_error_threshold must be in [0, 1]"),
        )

    def beam_skip(self) -> tuple[float, float, float] | None:
        """rangelib's ``beam_skip`` argument: (distance, threshold, error threshold), None when off."""
        if not self.do_beamskip:
            return None
        return (self.beam_skip_distance, self.beam_skip_threshold, self.beam_skip_error_threshold)


class LikelihoodFieldProbModel(LikelihoodFieldModel):
    """Per-particle log-likelihood of a scan under the likelihood field, with AMCL's beam skipping.

    Parameters are :class:`~localizer.core.sensors.likelihood_field.LikelihoodFieldModel`'s,
    with :class:`LikelihoodFieldProbParams`.

    Attributes
    ----------
    skipped : ndarray, shape (K,), bool
        The beams the last :meth:`log_weights` left out.
    beams_weighed : int
        How many beams the last :meth:`log_weights` summed over: the readings in
        ``[0, max_range)`` less the skipped ones. Augmented MCL's per-beam average
        (:class:`~localizer.core.recovery.RecoveryRule`) divides by it, not by the count of
        finite readings, so that skipped beams do not dilute it.
    """

    params: LikelihoodFieldProbParams

    def __init__(self, map: Map, params: LikelihoodFieldProbParams, *, max_range: float, ray_casting: RayCasting, caster: Any = None) -> None:
        super().__init__(map, params, max_range=max_range, ray_casting=ray_casting, caster=caster)
        self.skipped = np.zeros(0, bool)
        self.beams_weighed = 0

    def log_weights(
        self, poses: np.ndarray, ranges: np.ndarray, angles: np.ndarray, laser_pose: np.ndarray, out: np.ndarray | None = None
    ) -> np.ndarray:
        """:meth:`LikelihoodFieldModel.log_weights <localizer.core.sensors.likelihood_field.LikelihoodFieldModel.log_weights>` over the beams that are kept.

        Sets :attr:`skipped` and :attr:`beams_weighed`; the result is ``squash * sum of log p_k``
        over the kept beams, shape (N,), NaN for a non-finite pose.
        """
        ranges = np.ascontiguousarray(ranges, dtype=float)
        self.skipped = np.zeros(len(ranges), bool)
        weights = self._evaluate(poses, ranges, angles, laser_pose, out, beam_skip=self.params.beam_skip(), skipped=self.skipped)
        with np.errstate(invalid="ignore"):
            used = (ranges >= 0) & (ranges < self.max_range)
        self.beams_weighed = int(used.sum() - self.skipped.sum())
        return weights
