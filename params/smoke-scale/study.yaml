# smoke-scale preset: paper-distance's design (params/paper-distance/) in seconds, for the tests: the
# smoke preset with its distance trained for more updates, kept along the way, and planned by
# a1_scale with the smoke preset's video model and planner on its test goals.
base: smoke
notebooks: [a1_distance, a1_scale, a1_choices, tables]
tasks: [reach]
seeds: [0, 1]
