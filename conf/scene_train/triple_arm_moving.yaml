# @package _global_
# triple_arm_moving: the timed MDP around the circling post (docs/moving.md), 60 minutes on the
# 2-core machine. Trained from the start on the post's 6 cm orbit, the run learns nothing: the
# post sweeps the middle all three arms must cross. With the post all but still (a 1 mm orbit)
# the same MDP learns, so the run's first 31 minutes grow the orbit over three stages, one
# learner carried through them (mammrl.training.curriculum). Every stage's post has the same
# period, so its speed grows with its orbit; the networks read its position and velocity over
# each scene's own ranges and speed bound, so the inputs keep their scale from stage to stage.
train:
  max_wall_time_s: 3600
collector:
  init_random_frames: 0   # the carried policy collects from the first frame of each later stage
demos:
  episodes: 0             # scripted straight-at-the-goal episodes did not change the curve (docs/moving.md)
curriculum:
  - scene: triple_arm_moving
    max_wall_time_s: 900
    overrides: ["scene.obstacles.0.center=[0.001, 0.0, 0.5]", collector.init_random_frames=10240]
  - scene: triple_arm_moving
    max_wall_time_s: 480
    overrides: ["scene.obstacles.0.center=[0.02, 0.0, 0.5]"]
  - scene: triple_arm_moving
    max_wall_time_s: 480
    overrides: ["scene.obstacles.0.center=[0.04, 0.0, 0.5]"]
eval:
  action_noise: 0.5       # retries put a fixed noise on the mean's moves (as triple_arm)
  every_frames: 100000
