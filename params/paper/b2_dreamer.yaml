# Paper preset: B.2 of the appendix; the rest Dreamer's public defaults (README, B.2).
tasks: [reach, push, door]
seeds: [0, 1, 2, 3, 4]
episodes: 10000  # A.3
n_goals: 100  # A.3
iterations: 2000  # B.2
batch_size: 50  # Dreamer
batch_length: 30  # Dreamer's 50, cut to the dataset's 30-step trajectories
imagine_starts: 0  # every posterior state, as Dreamer
hand_reward: true  # B.2: reaching also with the end-effector distance
log_every: 10
checkpoint_every: 100
curve_every: 100
curve_goals: 20
n_gifs: 5
device: auto
