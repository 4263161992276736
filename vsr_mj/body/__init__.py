"""Bodies: morphologies, bodies from a genome, the MJCF robot."""
