# The motion-imitation environment of the A1 policies (authors' fork), as measured from the
# original code: shared/facts/motion-imitation.md. Angles in the robot's motor convention
# (A1: motor = URDF angle), per leg (abad, hip, knee) unless 12 values are given.
robot: a1
urdf: a1/a1.urdf
init_position: [0.0, 0.0, 0.32]
init_orientation: [0.0, 0.0, 0.0, 1.0]     # xyzw
init_motor_angles: [0.0, 0.9, -1.8]
pose_offset: [0.0, 0.67, -1.25]            # the Laikago offset, kept by the fork
motor_offset: [0.0, 0.0, 0.0]
motor_direction: [1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1]
kp: [100.0, 100.0, 100.0]
kd: [1.0, 2.0, 2.0]
action_bound: 0.75
toe_links: [FR_toe, FL_toe, RR_toe, RL_toe]
foot_links: [FR_toe, FL_toe, RR_toe, RL_toe]   # may touch the ground without a fall
motor_legs: [FR, FL, RR, RL]                # motor order = URDF leg order
settle_steps: 0                             # no settling at reset
