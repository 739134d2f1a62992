# @package _global_
# workcells: one network for the family's cells, 2 to 6 arms among 0 to 4 boxes (docs/workcells.md).
# Each episode draws a cell; the arm network reads its arms and boxes as tokens (the MLP cannot:
# its input is one cell's joints). One attention block: twice the frames of two per minute
# on dual_arm_layouts, and a higher held-out success at 20 minutes (docs/workcells.md).
network:
  arch: arms
  obstacle_tokens: true
  actor: [128]
  critic: [128]
  arm_embed: 64
  attention_layers: 1
train:
  max_wall_time_s: 3600   # the issue's budget: 60 minutes on the 2-core machine
eval:
  action_noise: 0.5       # as the layout scenes: a fixed noise on the retries escapes obstacles
demos:
  episodes: 600           # RRT-Connect paths, each in its own drawn cell (the whole family's stage)
curriculum:               # cells of 2 or 3 arms first (a 9-D template, quicker steps), then the whole family
  - {scene: workcells, max_wall_time_s: 1200, overrides: ["scene.cell.arms=[2, 3]", demos.episodes=0]}
