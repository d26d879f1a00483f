# paper-distance preset: Table 2's update count, and the distance kept along the way: its
# 8,000th update is the cpu preset's count on the appendix's data (the data's share of the
# gap told from the updates'); every other setting the cpu preset's (params/cpu/a1_distance.yaml).
method:
  iterations: 93750  # Table 2: 300 epochs
  keep_at: [8000, 25000, 50000]
