# The paper's ablation: SAC with beta = 0 exactly (mammrl.agents.sac_no_entropy)
name: sac_no_entropy
beta: 0.0
target_entropy: null      # no entropy term, no temperature to learn
gamma: 0.98
tau: 0.005
lr: 3.0e-4
grad_clip: null
