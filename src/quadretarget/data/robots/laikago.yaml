# Unitree Laikago, the z-up URDF with toes of pybullet_data (efforts 100 N m). Standing
# pose: the motion_imitation Laikago environment's initial pose, motor angles
# (0, 0.67, -1.25) per leg.
urdf: pybullet_data://laikago/laikago_toes_zup.urdf
foot_links: [toeFR, toeFL, toeRR, toeRL]
nominal_q: {canonical: [0.0, -0.67, 1.25]}
