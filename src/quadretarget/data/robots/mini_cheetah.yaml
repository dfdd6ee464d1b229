# MIT Mini Cheetah, the URDF of pybullet_data. What the URDF lacks is from the MIT
# Cheetah-Software dynamics model (shared/facts/hkd-mpc.md, "Mini Cheetah hardware numbers"):
# 3 N m rotor torque x gear ratios 6 / 6 / 9.33; rotor inertia 63e-6 kg m^2 reflected
# (x ratio^2); joint damping 0.01 N m s; dry friction 0.2 N m.
urdf: pybullet_data://mini_cheetah/mini_cheetah.urdf
foot_links: [toe_fr, toe_fl, toe_hr, toe_hl]
nominal_q: {canonical: [0.0, -0.8, 1.6]}
torque_limits: [18.0, 18.0, 28.0]
armature: [0.0023, 0.0023, 0.0055]
joint_damping: [0.01, 0.01, 0.01]
joint_friction: [0.2, 0.2, 0.2]
