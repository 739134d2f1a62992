# @package _global_
# preset=paper with SAC: the paper's fixed temperature beta = 0.2 on every scene (Table 2).
algo:
  target_entropy: null
