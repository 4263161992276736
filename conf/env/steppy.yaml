# Random steps across the robot's path: each 4 voxel sides long, up to a third of a side tall
# (what a robot can climb: vsr_mj/physics/terrain.py).
name: steppy
evolution: flat
terrain: {type: steppy, height: 0.33, width: 4, seed: 0, start: 2, length: 150}
terrains:
  steps1: {type: steppy, height: 0.33, width: 4, seed: 1, start: 2, length: 150}
  steps2: {type: steppy, height: 0.33, width: 4, seed: 2, start: 2, length: 150}
  flat_ground: {type: flat}
validation: [steps1, steps2, flat_ground]
