# cpu preset: B.2's method on smaller batches and fewer updates.
seeds: [0]  # smoke-scale training: one seed (the tables mark it)
method:
  iterations: 200
  batch_size: 16
  imagine_starts: 128
  checkpoint_every: 50
