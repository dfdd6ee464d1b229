# The motion-imitation environment of the Laikago policy (upstream), as measured from the
# original code: shared/facts/motion-imitation.md. Angles in the motor convention
# motor = (q_urdf - offset) * direction, per leg (abad, hip, knee) unless 12 values given.
robot: laikago
urdf: laikago/laikago_toes_limits.urdf
init_position: [0.0, 0.0, 0.48]
init_orientation: [0.5, 0.5, 0.5, 0.5]     # xyzw: Euler [pi/2, 0, pi/2], the URDF is y-up
init_motor_angles: [0.0, 0.67, -1.25]
pose_offset: [0.0, 0.67, -1.25]
motor_offset: [0.0, -0.6, 0.66]
motor_direction: [-1, 1, 1, 1, 1, 1, -1, 1, 1, 1, 1, 1]
kp: [220.0, 220.0, 220.0]
kd: [0.3, 2.0, 2.0]
action_bound: 6.2831854820251465
toe_links: [toeFR, toeFL, toeRR, toeRL]
foot_links: [FR_lower_leg, toeFR, FL_lower_leg, toeFL, RR_lower_leg, toeRR, RL_lower_leg, toeRL]
motor_legs: [FR, FL, RR, RL]                # motor order = URDF leg order
settle_steps: 0                             # no settling at reset
