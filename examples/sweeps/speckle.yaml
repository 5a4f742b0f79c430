# A setting compared over seeds: the speckle filter on and off, with and without spurious LiDAR returns.
#   sarbot sweep examples/sweeps/speckle.yaml --out runs/speckle --jobs 2
scenarios: [warehouse]
strategies: [gain]
seeds: "1-10"
configs:
  clean: {}
  clean-filtered: {scan_filter: {speckle: true}}
  spurious: {sim: {faults: {lidar_spurious_frac: 0.03}}}
  spurious-filtered: {sim: {faults: {lidar_spurious_frac: 0.03}}, scan_filter: {speckle: true}}
camera: false
max_time_s: 900
