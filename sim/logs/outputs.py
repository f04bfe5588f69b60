"""The planner's typed outputs (``planner.base.PlanOutput``) to MCAP topics, one writer per kind.

Each output named ``name`` goes to topic ``/planner/<name>``: a ``ScalarOutput`` as a JSON scalar
series, a ``DistributionOutput`` as a PointCloud around the vehicle, a ``VectorOutput`` as an arrow
and a ``PathOutput`` as a line strip. A planner with new outputs of these kinds needs no edit here.
"""

from __future__ import annotations

import numpy as np

from planner.base import DistributionOutput, PathOutput, PlanOutput, ScalarOutput, VectorOutput
from sim.logs.writer import EpisodeLogger


def output_topic(output: PlanOutput) -> str:
    return f"/planner/{output.name}"


def _scalar(logger: EpisodeLogger, t_s: float, origin_m: np.ndarray, o: ScalarOutput) -> None:
    logger.log_scalar(output_topic(o), t_s, float(o.value))


def _distribution(logger: EpisodeLogger, t_s: float, origin_m: np.ndarray, o: DistributionOutput) -> None:
    logger.log_direction_distribution(t_s, origin_m, o.dirs, o.probs, topic=output_topic(o))


def _vector(logger: EpisodeLogger, t_s: float, origin_m: np.ndarray, o: VectorOutput) -> None:
    logger.log_vector(t_s, origin_m, output_topic(o), o.vector)


def _path(logger: EpisodeLogger, t_s: float, origin_m: np.ndarray, o: PathOutput) -> None:
    logger.log_planned_path(t_s, o.points_m, topic=output_topic(o))


_WRITERS = {ScalarOutput: _scalar, DistributionOutput: _distribution, VectorOutput: _vector,
            PathOutput: _path}


def log_output(logger: EpisodeLogger, t_s: float, origin_m: np.ndarray, output: PlanOutput) -> None:
    """Write one planner output at sim time ``t_s`` (s), drawn around ``origin_m`` (3,) m world frame."""
    writer = _WRITERS.get(type(output))
    if writer is None:
        raise TypeError(f"unknown planner output kind {type(output).__name__}; expected one of "
                        f"{', '.join(k.__name__ for k in _WRITERS)}")
    writer(logger, t_s, origin_m, output)
