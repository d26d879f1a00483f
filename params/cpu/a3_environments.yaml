# cpu preset: the study's dataset and test goals (study.yaml), once for every seed.
seeds: [0]
