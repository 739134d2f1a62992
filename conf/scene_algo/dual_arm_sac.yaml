# @package _global_
# SAC on the paper's scene keeps the paper's fixed temperature beta = 0.2, so that the default
# run reproduces Table 3 (docs/tuning.md); every other scene learns beta (conf/algo/sac.yaml).
algo:
  target_entropy: null
