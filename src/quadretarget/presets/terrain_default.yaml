# Uneven ground (perturbation terrain_rms, MuJoCo only): a height field of smoothed Gaussian
# noise scaled to the requested RMS height over its rough part, flat around the world
# origin (where every run starts) and blended into the rough part beyond.
half_size: 8.0        # m, the field covers [-half_size, half_size]^2
resolution: 0.025     # m, grid spacing
correlation: 0.06     # m, standard deviation of the Gaussian smoothing
flat_radius: 0.4      # m, flat disc around the origin
blend: 0.4            # m, radial blend from flat to rough
depth: 0.1            # m, MuJoCo's base box below the field's lowest point
