# Even surface: gravity (0, 0, -9.8) throughout.
name: even
evolution: flat        # the scenario fitness is measured in (a key of `scenarios`)
validation: []         # scenarios the best individual is also run in after evolution
gravity_norm: 9.8      # |g| (m/s^2)
