# The paper's engine (Kriegman's Voxelyze fork): its material, its floor rule and its bond
# damper, which also resists the change of a bond's rest length (a commanded side change kicks
# the neighbours). Matched against benchmarks/data/open_loop.csv (benchmarks/parity.py).
# How each value enters the model: vsr_mj/robot.py (bonds), vsr_mj/simulation.py (floor).
side_m: 0.01              # s0, rest voxel side (m)
density_kg_m3: 1.0e6      # 1 kg per voxel
youngs_modulus_pa: 5.0e6  # E; a bond's stretch stiffness is E * s0 = 5e4 N/m
poisson_ratio: 0.35       # sets the torsion of a `beam` bond
bond_layout: beam         # 17 tendons per bond matching the beam (vsr_mj/robot.py); x8: 8 face diagonals
link_damping_ratio: 1.0   # a bond's axial damper is zeta * sqrt(m E s0) = 224 N s/m
bond_damper: strain_rate  # damps d(length - rest length)/dt, as Voxelyze does
global_damping_ratio: 0.01  # each voxel against the world: zeta * 2 sqrt(m E s0) = 4.5 N s/m
floor: centre             # Voxelyze's floor force at each voxel's centre, no moment
floor_depth: commanded    # penetration 0.5 * commanded side - z
contact_stiffness_ratio: 2.0  # floor stiffness 2 E s0 = 1e5 N/m per voxel
floor_damping_ratio: 0.8  # floor damper zeta * 2 sqrt(m E s0) = 358 N s/m
static_friction: 1.0      # a voxel at rest sticks while the lateral force is below mu_s N
dynamic_friction: 0.5     # a sliding voxel feels mu_d N against its motion
friction: 1.0             # MuJoCo's coefficient, for voxel-voxel contacts
collision_shape: box      # voxel-voxel collision geometry: box (side s0) or sphere (diameter s0)
