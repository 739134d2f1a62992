# The MAMMDP of the paper (Table 2; docs/scene.md). mammrl.envs.make_env takes
# every key here as a keyword, and these values are its defaults.
alpha: 0.3813          # step size: q' = q + alpha * a + noise (rad)
eta: 0.2               # goal reached when ||q - q_goal|| <= eta * alpha
noise_std: 0.002       # sigma_e of the environment noise N(0, sigma_e^2 I) (rad)
substeps: 5            # the move q -> q' is checked at this many evenly spaced points ending at q'
max_steps: 100         # T: an episode is truncated after this many steps
exact_check_step: null # if set (rad), also check each executed move at this joint-space spacing
