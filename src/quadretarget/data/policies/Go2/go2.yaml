# The Go2 walking policy's description (quadretarget.source.policy_config), written once
# from unitree_rl_gym's deploy configuration of it (deploy/deploy_mujoco/configs/go2.yaml,
# commit a1a6e8d; see README.md beside this file). `quadretarget rollout --policy
# motion.pt --policy-config go2.yaml` runs it; unknown keys are errors.
robot: go2
# the policy's joint order: the Go2 MJCF's actuators, legs FL, FR, RL, RR, each hip, thigh, calf
joint_names: [FL_hip_joint, FL_thigh_joint, FL_calf_joint,
              FR_hip_joint, FR_thigh_joint, FR_calf_joint,
              RL_hip_joint, RL_thigh_joint, RL_calf_joint,
              RR_hip_joint, RR_thigh_joint, RR_calf_joint]
default_pose: [0.1, 0.8, -1.5,  -0.1, 0.8, -1.5,   # rad, the robot's own joint angles
               0.1, 1.0, -1.5,  -0.1, 1.0, -1.5]
sim_dt: 0.002          # s, MuJoCo's step (simulation_dt)
decimation: 10         # physics steps per policy step: the policy runs at 50 Hz (control_decimation)
action:
  scale: 0.25          # joint target = default_pose + 0.25 x action (action_scale)
  clip: null           # the deploy script clips nothing
pd:                    # torque = kp (target - q) - kd qd, every physics step (kps, kds)
  kp: 20.0
  kd: 0.5
observation:
  terms:
    - {name: lin_vel, scale: 2.0}              # lin_vel_scale; base frame, as trained
    - {name: ang_vel, scale: 0.25}             # ang_vel_scale
    - {name: gravity_vec}
    - {name: commands, scale: [2.0, 2.0, 0.25]}  # cmd_scale
    - {name: dof_pos, scale: 1.0}              # dof_pos_scale, minus default_pose
    - {name: dof_vel, scale: 0.05}             # dof_vel_scale
    - {name: actions}
  clip: null
  history: 1
  history_order: time
  lin_vel_frame: base  # the published deploy script feeds the world frame: see README.md
commands:
  yaw: rate
