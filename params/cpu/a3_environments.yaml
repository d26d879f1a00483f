# cpu preset: the study's dataset and test goals (study.yaml).
