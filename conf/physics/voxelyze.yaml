# Kriegman's Voxelyze set-up (DESIGN.md §3); how the tendons derive from it: vsr_mj/robot.py.
side_m: 0.01              # s0, rest voxel side (m)
density_kg_m3: 1.0e6      # 1 kg per voxel
youngs_modulus_pa: 5.0e6  # E; a bond's stretch stiffness is E * s0 = 5e4 N/m
friction: 1.0             # sliding friction (MuJoCo has a single coefficient)
link_damping_ratio: 1.0   # zeta of a bond's stretch mode
floor_damping_ratio: 0.8  # zeta of the voxel-floor contact
global_damping_ratio: 0.01  # zeta of each voxel against the world (viscosity)
contact_stiffness_ratio: 1.0  # floor contact stiffness per voxel mass, relative to one bond
collision_shape: box      # voxel collision geometry: box (side s0) or sphere (diameter s0)
