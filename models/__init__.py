"""vsr_mj's MJCF assets (the repository's models/ folder, shipped as vsr_mj.models)."""
