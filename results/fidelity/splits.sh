# The three sb120 splits of issue 14's fidelity study, sourced by the scripts that fly them:
# the committed split (the sphere_box:120 episodes, protocol seed 0), the tuning split
# (worlds from seed 1000, protocol seed 1; twenty-second session) and the confirmatory split
# (worlds from seed 2000, protocol seed 2; twenty-seventh session). DIR is the folder under
# results/fidelity that holds each split's cells.
# shellcheck disable=SC2034  # read by the scripts that source this file
declare -A WORLD=([committed]=sphere_box:120 [tune]=sphere_box:120:1000 [confirm]=sphere_box:120:2000)
declare -A SEED=([committed]=0 [tune]=1 [confirm]=2)
declare -A DIR=([committed]=sb120 [tune]=sb120_tune [confirm]=sb120_confirm)
