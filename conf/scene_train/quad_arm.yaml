# @package _global_
# quad_arm: beyond the paper's 6-D cell, 2,000 PRM paths start the replay, so that HER
# has successful episodes to relabel from the first update (docs/scaling.md measures why).
demos:
  episodes: 2000
