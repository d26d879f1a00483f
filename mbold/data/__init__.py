"""A.3's data: the random-policy datasets (``dataset``), the goals a learner trains on
(``goals``: future-goal relabelling, k-NN negatives) and the 100 fixed test goals
(``testgoals``)."""
