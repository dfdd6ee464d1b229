"""Physical constants shared by the model, the MPC and the target simulators."""

GRAVITY = 9.81  # m/s^2 (the policies' own PyBullet environment uses 10: source/env presets)
