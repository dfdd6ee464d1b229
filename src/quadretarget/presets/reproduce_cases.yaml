# `quadretarget reproduce`: the paper's simulation results (Li, Yu, Zhang, Wensing), as cases.
# Paths are relative to the data folder (--data). Loaded by quadretarget.eval.catalogue
# (unknown keys are errors).
target: mini_cheetah   # every case retargets onto this robot ...
sim: mujoco            # ... in this simulator
duration: 20.0         # s of source motion each case rolls out (after the policy's warm-up)
                       # unless --duration says otherwise; the closed loop tracks the whole
                       # reference: lead-in stand and blend-in, that motion, lead-out stand
snapshots: 5           # snapshot columns per case
video_fps: 20.0        # frames per simulated second of --video
thresholds:            # the paper bars: the paper's result reproduced, RMS against the
                       # (adjusted) roll-out reference; the baseline falls within fall_before
  key: paper_bars      # the summary.json key
  label: paper bars    # the name printed and in the report
  vx: 0.15             # m/s, heading frame
  vy: 0.15             # m/s
  z: 0.03              # m, CoM height
  roll: 0.08           # rad
  pitch: 0.08          # rad
strict_thresholds:     # the fidelity bars: the same RMS, stricter, on the retargeted cases
  key: fidelity_bars
  label: fidelity bars
  vx: 0.10             # m/s
  vy: 0.10             # m/s
  z: 0.02              # m
  roll: 0.06           # rad
  pitch: 0.06          # rad
  yaw: 0.05            # rad
margins:               # --margins: per retargeted case, closed loops on the same reference,
                       # each with one perturbation alone
  latency_40ms:
    latency: 0.04      # s, fixed policy lag
  payload_30pct:
    payload_fraction: 0.3   # x the target's total mass, a point mass on the trunk
  friction_0_5:
    friction: 0.5      # ground-foot friction coefficient
# Retargeted cases: roll-out on the source robot -> reference -> HKD-MPC. velocity_scale and
# max_height: a number, or auto (reference.scaling's automatic size adaptation); max_height
# null: no cap; height_scale: a number, or null (target / source nominal CoM height).
# paper: the paper's hand-set values, printed next to the chosen ones (null: not a paper case).
cases:
  a1_trot:
    source: a1
    policy: policies/A1/trot02.zip
    motion: motions/A1/trot.txt
    title: "A1 trot -> Mini Cheetah"
    velocity_scale: auto
    height_scale: null
    max_height: auto
    paper: {velocity_scale: 1.0, height_scale: null, max_height: null}
  laikago_pace:
    source: laikago
    policy: policies/Laikago/dog_pace.zip
    motion: motions/Laikago/dog_pace.txt
    title: "Laikago pace -> Mini Cheetah"
    velocity_scale: auto
    height_scale: null
    max_height: auto
    paper: {velocity_scale: 0.5, height_scale: 1.0, max_height: 0.28}  # v x 0.5, z <= 0.28 m
  a1_left_turn:
    source: a1
    policy: policies/A1/left_turn_01.zip
    motion: motions/A1/left_turn0.txt
    title: "A1 left turn -> Mini Cheetah"
    velocity_scale: auto
    height_scale: null
    max_height: auto
    paper: {velocity_scale: 1.0, height_scale: null, max_height: null}
  a1_pace:               # the stretch case: 1.03 m/s, a hop on one diagonal
    source: a1
    policy: policies/A1/pace_03.zip
    motion: motions/A1/pace.txt
    title: "A1 pace (pace_03) -> Mini Cheetah"
    velocity_scale: auto
    height_scale: null
    max_height: auto
    paper: null          # not in the paper
  mc_trot:               # the Mini Cheetah's own trot policy (trot_02) retargeted onto itself
    source: mini_cheetah
    policy: policies/MC/trot_02.zip
    motion: motions/MC/trot.txt
    title: "Mini Cheetah trot (trot_02) -> Mini Cheetah (self-retarget)"
    velocity_scale: auto
    height_scale: null
    max_height: auto
    paper: null          # not in the paper
  go2_walk:              # a velocity-command policy (unitree_rl_gym's Go2, TorchScript), run in
    source: go2          #   MuJoCo on the Go2's own model along the demonstration schedule
    policy: policies/Go2/motion.pt
    policy_config: policies/Go2/go2.yaml   # the packaged description where --data lacks it
    commands: demo       # stand 1 s, 0.5 m/s 4 s, 1.0 m/s 4 s, turn 1 rad/s at 0.5 m/s 4 s,
                         # sideways 0.3 m/s 3 s, stop 2 s
    title: "Go2 walk (command policy) -> Mini Cheetah"
    velocity_scale: auto
    height_scale: null
    max_height: auto
    paper: null          # not in the paper
baseline:              # paper Fig. 4: the source policy directly on the target (PyBullet)
  name: baseline
  source: a1
  policy: policies/A1/trot02.zip
  motion: motions/A1/trot.txt
  title: "Baseline: A1 trot policy directly on the Mini Cheetah (PyBullet)"
  sim: pybullet
  max_duration: 5.0    # s; it falls within a couple of steps
  fall_before: 3.0     # s; the threshold: it must fall before this
