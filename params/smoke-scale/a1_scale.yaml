# smoke-scale preset: rung (ii) with the distance kept along training on seed 0 alone.
evaluation:
  diagnostic_seeds: [0]
