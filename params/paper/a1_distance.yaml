# Paper preset: Table 2 of the appendix (A.1). Five training seeds (A.3).
method:
  iterations: 93750  # Table 2: 300 epochs
  batch_size: 64  # Table 2: 32 future-goal + 32 negative-goal transitions
  knn_frames: 200000  # A.1: frames in the k-NN graph
  p: 0.3  # Table 2: goal relabeling sampling parameter
  gamma: 0.8  # Table 2: discount factor
  lr: 0.0003  # Table 2: Adam learning rate
  polyak: 0.995  # Table 2: target network update Polyak factor
  policy_noise: 0.1  # Table 2: actor network noise sigma
  noise_clip: 0.2  # Table 2: actor network maximum noise magnitude
  cql: true  # A.1: Lagrangian CQL
  cql_actions: 10  # Table 2: CQL number of randomly selected actions
  cql_tau: {door: 10.0, push: 3.0, reach: 3.0}  # Table 2: CQL slack parameter per task
  alpha_lr: 0.001  # Table 2: CQL Lagrange multiplier learning rate
  cql_gap: release  # logsumexp over the random actions minus log 10, averaged over the two critics
  negative_goals: {door: true, push: true, reach: false}  # the release trains reaching without k-NN negatives
  negatives_share_transitions: true  # a negative goal swaps the goal of a future-goal example
  action_join: fc1  # the action joins the critic after its first linear layer
  encoder: appendix  # A.1's stride-2 encoder (the release's 4th conv has stride 1: A.1 stands)
  image_range: symmetric  # images in [-1, 1]
  r_step: 1.0  # A.1: reward 1 per step
  r_goal: 10.0  # A.1: reward 10 on reaching the goal
  log_every: 100
  checkpoint_every: 2000
  diagnostics_every: 5000
  diagnostics_pairs: 1000
evaluation:
  eval_pairs: 5000
