plugins: [closest_frontier.py]
explore:
  strategy_options: {min_cluster_cells: 20}
