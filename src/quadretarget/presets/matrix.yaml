# `quadretarget matrix`: every walking source policy x every target robot.
# Loaded by quadretarget.eval.matrix (unknown keys are errors). Sources are retargeted
# cases of reproduce_cases.yaml (their policy, motion, source robot and scales: auto);
# targets are robots (names or robot description files).
sources: [a1_trot, a1_left_turn, laikago_pace, mc_trot, go2_walk]  # go2_walk: a command policy (MuJoCo)
targets: [mini_cheetah, a1, laikago, aliengo, go2]
sim: mujoco              # the closed loops' simulator
duration: 20.0           # s of source motion each roll-out carries after the policy's warm-up
                         # (--duration); the closed loop tracks the whole reference made from it
baseline_duration: 5.0   # s, at most, of the direct transfer (the source policy on the target)
native:                  # the native comparison: a policy trained on the target, in its own
  source: mc_trot        #   environment (PyBullet), against ...
  retargeted: a1_trot    #   ... this source retargeted onto that robot (HKD-MPC)
