# Unitree Aliengo, the URDF of pybullet_data (efforts 44.4 N m).
urdf: pybullet_data://aliengo/aliengo.urdf
foot_links: [FR_toe, FL_toe, RR_toe, RL_toe]
nominal_q: {canonical: [0.0, -0.8, 1.6]}
