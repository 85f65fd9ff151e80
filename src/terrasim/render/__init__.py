"""Off-screen rendering from saved runs: rut images, profiles, videos, meshes, a 3-D view. No simulator, no GPU."""
