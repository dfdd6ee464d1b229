# `quadretarget reproduce`: the paper's simulation results (Li, Yu, Zhang, Wensing), as cases.
# Paths are relative to the data folder (--data). Loaded by quadretarget.eval.catalogue
# (unknown keys are errors).
target: mini_cheetah   # every case retargets onto this robot ...
sim: mujoco            # ... in this simulator
duration: 20.0         # s each case tracks unless --duration says otherwise
snapshots: 5           # snapshot columns per case
video_fps: 20.0        # frames per simulated second of --video
thresholds:            # issue 6's "done when", RMS against the (adjusted) roll-out reference
  vx: 0.15             # m/s, heading frame
  vy: 0.15             # m/s
  z: 0.03              # m, CoM height
  roll: 0.08           # rad
  pitch: 0.08          # rad
cases:                 # retargeted: roll-out on the source robot -> reference -> HKD-MPC
  a1_trot:
    source: a1
    policy: policies/A1/trot02.zip
    motion: motions/A1/trot.txt
    title: "A1 trot -> Mini Cheetah"
    velocity_scale: 1.0
    height_scale: null   # null: target / source nominal CoM height
    max_height: null     # m, null: no cap
  laikago_pace:          # the paper's adjustment of the Laikago: v x 0.5, CoM height <= 0.28 m
    source: laikago
    policy: policies/Laikago/dog_pace.zip
    motion: motions/Laikago/dog_pace.txt
    title: "Laikago pace -> Mini Cheetah (v x0.5, z <= 0.28 m)"
    velocity_scale: 0.5
    height_scale: 1.0
    max_height: 0.28
  a1_left_turn:
    source: a1
    policy: policies/A1/left_turn_01.zip
    motion: motions/A1/left_turn0.txt
    title: "A1 left turn -> Mini Cheetah"
    velocity_scale: 1.0
    height_scale: null
    max_height: null
baseline:              # paper Fig. 4: the source policy directly on the target (PyBullet)
  name: baseline
  source: a1
  policy: policies/A1/trot02.zip
  motion: motions/A1/trot.txt
  title: "Baseline: A1 trot policy directly on the Mini Cheetah (PyBullet)"
  sim: pybullet
  max_duration: 5.0    # s; it falls within a couple of steps
  fall_before: 3.0     # s; the threshold: it must fall before this
