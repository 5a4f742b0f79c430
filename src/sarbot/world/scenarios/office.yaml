# An office floor: a corridor along y = 0 with three rooms to the north and two to the south, joined by
# 1.0 m doorways. Fire (with smoke) in the north-east room, victims in the north-west and south-east rooms.
name: office
size: [14, 10]
wall_thickness: 0.2
wall_height: 1.0
walls:
  # north corridor wall, y = 1, doorways x in [-5.5, -4.5], [-0.5, 0.5], [4.0, 5.0]
  - {start: [-7.0, 1.0], end: [-5.5, 1.0], thickness: 0.1}
  - {start: [-4.5, 1.0], end: [-0.5, 1.0], thickness: 0.1}
  - {start: [0.5, 1.0], end: [4.0, 1.0], thickness: 0.1}
  - {start: [5.0, 1.0], end: [7.0, 1.0], thickness: 0.1}
  # north room dividers
  - {start: [-2.5, 1.0], end: [-2.5, 5.0], thickness: 0.1}
  - {start: [2.5, 1.0], end: [2.5, 5.0], thickness: 0.1}
  # south corridor wall, y = -1, doorways x in [-3.5, -2.5], [2.5, 3.5]
  - {start: [-7.0, -1.0], end: [-3.5, -1.0], thickness: 0.1}
  - {start: [-2.5, -1.0], end: [2.5, -1.0], thickness: 0.1}
  - {start: [3.5, -1.0], end: [7.0, -1.0], thickness: 0.1}
  # south room divider
  - {start: [0.0, -1.0], end: [0.0, -5.0], thickness: 0.1}
obstacles:
  - {shape: box, center: [0.0, 3.6], size: [1.2, 0.6], height: 0.75, yaw: 0.0}
  - {shape: box, center: [-4.5, -3.8], size: [1.4, 0.7], height: 0.75, yaw: 0.0}
  - {shape: cylinder, center: [-5.5, 2.4], radius: 0.25, height: 1.0}
fires:
  - {center: [5.2, 3.6], size: [0.6, 0.6], height: 0.9}
smoke:
  - {center: [5.2, 3.6], radius: 1.0, height: 1.8, density: 0.35}
victims:
  - {center: [-4.8, 3.8], radius: 0.3, height: 1.2}
  - {center: [4.6, -3.6], radius: 0.3, height: 1.2}
robot:
  start: [-6.0, 0.0, 0.0]
