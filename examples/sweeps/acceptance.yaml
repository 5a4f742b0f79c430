# The warehouse acceptance run (camera and detector on, 20 seeds; about 25 min on 2 cores), and random buildings
# 1-20, each with its own seed (benchmarks/acceptance.py runs the same):
#   sarbot sweep examples/sweeps/acceptance.yaml --out runs/acceptance
scenarios: [warehouse, "random:1-20"]
strategies: [gain]
seeds: "1-20"
seed_per_building: true
camera: true
max_time_s: 900
