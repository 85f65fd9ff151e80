"""Design and identification with gradients: ``optimise`` (the best centre of gravity, pull height, wheel width)
and ``identify`` (soil constants fitted to measured wheel curves)."""
