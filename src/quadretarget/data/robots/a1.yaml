# Unitree A1, the URDF of pybullet_data (efforts 20 / 55 / 55 N m). Standing pose: the
# motion_imitation A1 environment's initial pose, URDF angles (0, 0.9, -1.8) per leg.
urdf: pybullet_data://a1/a1.urdf
foot_links: [FR_toe, FL_toe, RR_toe, RL_toe]
nominal_q: {canonical: [0.0, -0.9, 1.8]}
