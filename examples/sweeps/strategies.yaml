# Every exploration strategy over 10 seeds in the three built-in worlds, no camera (about 25 min on 2 cores):
#   sarbot sweep examples/sweeps/strategies.yaml --out runs/strategies
scenarios: [warehouse, office, hall]
strategies: [gain, tour, nearest, random, largest]
seeds: "1-10"
camera: false
max_time_s: 900
