# Paper preset: B.2 of the appendix; the rest Dreamer's public defaults (docs/methods.md, B.2).
method:
  iterations: 2000  # B.2
  batch_size: 50  # Dreamer
  batch_length: 30  # Dreamer's 50, cut to the dataset's 30-step trajectories
  imagine_starts: 0  # every posterior state, as Dreamer
  log_every: 10
  checkpoint_every: 100
evaluation:
  hand_reward: true  # B.2: reaching also with the end-effector distance
  curve_every: 100
  curve_goals: 20
  n_gifs: 5
