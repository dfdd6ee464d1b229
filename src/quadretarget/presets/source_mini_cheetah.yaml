# The motion-imitation environment of the Mini Cheetah policies (the paper authors' fork,
# robot_type "MC": robots/mini_cheetah.py, envs/env_builder.py), as measured from the
# original code: shared/facts/motion-imitation.md, "Mini Cheetah as a source robot".
# Everything not set here is as for the A1 (filter, interpolation, +-0.2 rad clip, timing,
# latency, plane, gravity, solver iterations, cone friction). The URDF's own numbers
# (geometry, masses, the toes' <contact> friction 3.0 / spinning 0.3 / stiffness 30000 /
# damping 1000) come from the URDF as PyBullet loads it and are not repeated here.
# Angles in the motor convention (motor = URDF angle: JOINT_DIRECTIONS +1, JOINT_OFFSETS 0),
# per leg (abad, hip, knee) unless 12 values are given; 12-value lists in motor order.
robot: mini_cheetah
urdf: mini_cheetah/mini_cheetah.urdf        # URDF_FILENAME, found in pybullet_data
init_position: [0.0, 0.0, 0.3]              # INIT_POSITION
init_orientation: [0.0, 0.0, 0.0, 1.0]      # xyzw, identity
init_motor_angles: [0.0, -0.8, 1.6]         # INIT_MOTOR_ANGLES (mini_cheetah_pose_utils.py)
pose_offset: [0.0, -0.8, 1.6]               # MiniCheetahPoseOffsetGenerator (= the start pose)
motor_offset: [0.0, 0.0, 0.0]               # JOINT_OFFSETS
motor_direction: [1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1]   # JOINT_DIRECTIONS
kp: [80.0, 80.0, 80.0]                      # ABDUCTION/HIP/KNEE_P_GAIN
kd: [2.0, 1.0, 1.0]                         # ABDUCTION/HIP/KNEE_D_GAIN
action_bound: 3.140000104904175             # env_builder action_limit 3.14, as float32
toe_links: [toe_fr, toe_fl, toe_hr, toe_hl]  # contacts: FR, FL, RR, RL (h = hind = R)
# allow_knee_contact=True: the shanks join the foot links (_BuildUrdfIds), not a fall
foot_links: [shank_fr, toe_fr, shank_fl, toe_fl, shank_hr, toe_hr, shank_hl, toe_hl]
motor_legs: [FL, RL, FR, RR]                # MOTOR_NAMES order: joint ids 4-6, 12-14, 0-2, 8-10
settle_steps: 500                           # _SettleDownForReset: 0.5 s of PD on the start pose
