# A cluttered hall: two rows of shelving with 0.7 m passages between the units, pillars, crates, two fires
# with smoke and three victims.
name: hall
size: [20, 14]
wall_thickness: 0.2
wall_height: 1.2
obstacles:
  # shelf row north (y = 3): units 2.3 m long, 3 m apart -> 0.7 m passages
  - {shape: box, center: [-7.0, 3.0], size: [2.3, 1.0], height: 1.2}
  - {shape: box, center: [-4.0, 3.0], size: [2.3, 1.0], height: 1.2}
  - {shape: box, center: [-1.0, 3.0], size: [2.3, 1.0], height: 1.2}
  - {shape: box, center: [2.0, 3.0], size: [2.3, 1.0], height: 1.2}
  - {shape: box, center: [5.0, 3.0], size: [2.3, 1.0], height: 1.2}
  # shelf row south (y = -3), offset by half a unit
  - {shape: box, center: [-5.5, -3.0], size: [2.3, 1.0], height: 1.2}
  - {shape: box, center: [-2.5, -3.0], size: [2.3, 1.0], height: 1.2}
  - {shape: box, center: [0.5, -3.0], size: [2.3, 1.0], height: 1.2}
  - {shape: box, center: [3.5, -3.0], size: [2.3, 1.0], height: 1.2}
  - {shape: box, center: [6.5, -3.0], size: [2.3, 1.0], height: 1.2}
  # pillars along the aisle
  - {shape: cylinder, center: [-5.0, 0.5], radius: 0.25, height: 1.5}
  - {shape: cylinder, center: [0.0, -0.5], radius: 0.25, height: 1.5}
  - {shape: cylinder, center: [4.0, 0.6], radius: 0.25, height: 1.5}
  - {shape: cylinder, center: [7.5, -0.4], radius: 0.3, height: 1.5}
  # crates in the corners
  - {shape: box, center: [8.0, 5.5], size: [1.5, 1.5], height: 0.8, yaw: 0.4}
  - {shape: box, center: [-8.0, -5.5], size: [1.2, 1.2], height: 0.8, yaw: 0.3}
  - {shape: cylinder, center: [-1.5, 5.6], radius: 0.35, height: 0.9}
fires:
  - {center: [8.5, -5.5], size: [0.6, 0.6], height: 0.8}
  - {center: [-3.0, 5.6], size: [0.8, 0.8], height: 1.0}
smoke:
  - {center: [8.5, -5.5], radius: 1.2, height: 2.0, density: 0.5}
  - {center: [-3.0, 5.6], radius: 1.2, height: 2.0, density: 0.45}
victims:
  - {center: [-8.5, 5.5], radius: 0.3, height: 1.2}
  - {center: [3.5, -5.5], radius: 0.3, height: 1.2}
  - {center: [5.5, 5.5], radius: 0.3, height: 1.2}
robot:
  start: [-8.5, 0.0, 0.0]
