# Even surface: gravity (0, 0, -9.8) throughout.
name: even
evolution: flat        # the scenario fitness is measured in (a key of `scenarios`)
# validation (none) and gravity_norm (9.8 m/s^2): the schema's defaults (`EnvConfig`, vsr_mj/config/schemas.py)
