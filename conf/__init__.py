"""vsr_mj's Hydra configs (the repository's conf/ folder, shipped as vsr_mj.conf)."""
