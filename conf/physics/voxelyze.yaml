# The paper's engine (Kriegman's Voxelyze fork): its material, its floor rule and its bond
# damper, which also resists the change of a bond's rest length (a commanded side change kicks
# the neighbours). Matched against benchmarks/data/open_loop.csv (benchmarks/parity.py).
# Its values are the schema's defaults, kept in one place (`PhysicsConfig` in vsr_mj/config/schemas.py,
# with what each one means; how they enter the model: docs/design.md, "The physical model").
# `python -m vsr_mj.main --cfg job` prints them.
