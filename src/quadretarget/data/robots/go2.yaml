# Unitree Go2, from unitreerobotics/unitree_rl_gym a1a6e8d (BSD-3-Clause, go2/LICENSE; what
# was changed: go2/README.md). Masses, inertias, axes, limits and efforts (23.7 / 23.7 /
# 35.55 N m) are the URDF's; the standing pose is derived (presets/robot_defaults.yaml).
# The joints' rotor inertia, damping and dry friction are those of the makers' own MuJoCo
# model (go2.xml's joint defaults: armature 0.01, damping 0.001, frictionloss 0.1).
urdf: go2/urdf/go2.urdf
mjcf: go2/mjcf/go2.xml
foot_links: [FR_foot, FL_foot, RR_foot, RL_foot]
armature: [0.01, 0.01, 0.01]
joint_damping: [0.001, 0.001, 0.001]
joint_friction: [0.1, 0.1, 0.1]
