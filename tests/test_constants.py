"""The paper's shared constants (``scenes.constants``) and every config that carries one agree."""

from __future__ import annotations

import pytest

from planner.checkpoint import load_model
from planner.decoding import DecodeConfig
from planner.learned import weights_path
from planner.networks import NetworkConfig
from scenes import constants as C
from scenes.halton import DEFAULT_N_RAYS
from scenes.sampling import SamplingConfig
from scenes.summary import RepresentativeGoalConfig
from sim.sensing.rays import SensorConfig
from sim.vehicles import PointMassConfig, QuadrotorConfig
from training.dataset import DatasetConfig
from training.train import TrainConfig


def test_every_config_carries_the_shared_constants():
    assert SensorConfig().max_range_m == NetworkConfig().max_range_m == DatasetConfig().max_range_m \
        == C.RAY_RANGE_M == 10.0
    assert SensorConfig().n_rays == DEFAULT_N_RAYS == NetworkConfig().n_rays == DatasetConfig().n_rays \
        == C.N_RAYS == 1024
    assert PointMassConfig().dt_s == QuadrotorConfig().dt_s == C.PLANNER_DT_S == 0.04
    assert DecodeConfig().top_k == NetworkConfig().top_k == TrainConfig().top_k == C.TOP_K == 50
    assert SamplingConfig().esdf_margin_m == RepresentativeGoalConfig().margin_m == C.ESDF_MARGIN_M == 0.4
    assert QuadrotorConfig().physics_dt_s == C.PHYSICS_DT_S == 0.002


def test_the_scene_steps_at_the_physics_timestep():
    from scenes.scene import load_scene

    assert load_scene("sphere_box:5:0").model.opt.timestep == pytest.approx(C.PHYSICS_DT_S)


@pytest.mark.parametrize("name", ["ffn", "sffn", "rnn", "ffn_ft", "ffn_ftc", "ffn_mix", "rnn_mix"])
def test_shipped_networks_were_trained_with_the_sensor_they_fly_with(name):
    path = weights_path(name)
    if not path.is_file():
        pytest.skip(f"{path} not shipped")
    _, cfg = load_model(path)
    assert (cfg.n_rays, cfg.max_range_m) == (SensorConfig().n_rays, SensorConfig().max_range_m)
