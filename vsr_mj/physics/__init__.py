"""The physical model: bond constants, the compiled kernels, terrains, gravity scenarios, the arena, body groups, the simulation, the step's stability."""
