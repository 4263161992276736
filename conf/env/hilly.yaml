# Smooth random hills (vsr_mj/physics/terrain.py), 2 voxel sides ahead of the robot on the even surface's
# gravity: evolved on one seed of hills, validated on three others (rho as for the scenarios).
# Combine with a gravity scenario: env=hilly env.evolution=uneven.
name: hilly
evolution: flat
terrain: {type: hilly, height: 1.0, wavelength: 8, seed: 0, start: 2, length: 150}
terrains:
  hills1: {type: hilly, height: 1.0, wavelength: 8, seed: 1, start: 2, length: 150}
  hills2: {type: hilly, height: 1.0, wavelength: 8, seed: 2, start: 2, length: 150}
  hills3: {type: hilly, height: 1.0, wavelength: 8, seed: 3, start: 2, length: 150}
  flat_ground: {type: flat}
validation: [hills1, hills2, hills3, flat_ground]
