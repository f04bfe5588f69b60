"""The paper's constants shared across stages, each defined once here (Meijer et al.; rmp_dl configs).

Every module that needs one imports it from here: the sensor, the networks, the dataset and the
vehicles agree by construction, and ``tests/test_constants.py`` checks the configs that carry them.
"""

RAY_RANGE_M = 10.0      # L: ray length, and the networks' distance scaling (d / L)
N_RAYS = 1024           # Halton rays in = Halton directions out (N_sqrt = 32 in reactive_avoidance)
PLANNER_DT_S = 0.04     # rmp_dl general_config.yml planner.dt: 25 Hz planner period
TOP_K = 50              # rmp_dl max_sum50_decoder: top-k decoding of the direction distribution
PHYSICS_DT_S = 0.002    # MuJoCo timestep: 500 Hz physics and quadrotor control
ESDF_MARGIN_M = 0.4     # paper: start and goal at least 0.4 m from any obstacle (ESDF)
