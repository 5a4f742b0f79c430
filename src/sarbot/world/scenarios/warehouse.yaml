# The reference system's world (DESIGN.md section 1): 16 m x 16 m room, two boxes, one fire, two victims.
name: warehouse
size: [16, 16]
wall_thickness: 0.2
wall_height: 1.0
obstacles:
  - {shape: box, center: [-4, -4], size: [2, 2], height: 1.0, yaw: 0.0}
  - {shape: box, center: [4, -4], size: [2, 2], height: 1.0, yaw: 0.0}
fires:
  - {center: [5, 3], size: [0.8, 0.8], height: 1.0}
victims:
  - {center: [-5, 5], radius: 0.3, height: 1.2}
  - {center: [3, -5], radius: 0.3, height: 1.2}
robot:
  start: [0.0, 0.0, 0.0]
