"""Runners of the commands other than a mission: bag replay, the reference's experiments (reproduce), SLAM on
Carmen logs, goals on a known map, scripted drives. Each composes the layers' public entry points and returns
data; the CLI prints it."""
