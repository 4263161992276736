# A plane rising along +x at `angle` degrees (negative: downhill), from 2 voxel sides ahead of the
# robot (vsr_mj/physics/terrain.py); validated downhill and on flat ground.
name: slope
evolution: flat
terrain: {type: slope, angle: 5, start: 2, length: 150}
terrains:
  downhill: {type: slope, angle: -5, start: 2, length: 150}
  flat_ground: {type: flat}
validation: [downhill, flat_ground]
