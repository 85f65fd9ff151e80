"""A particle soil: MLS-MPM sand (Drucker-Prager in Hencky strain) under a rigid wheel, in Warp and Taichi from one
physics source. See ``README.md``."""
