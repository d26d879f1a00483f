# cpu preset: B.4's method, fewer updates and a smaller graph.
method:
  iterations: 3000
  graph_size: 300  # the graph's pairs are scored one by one: their number grows as its square
