# `quadretarget demo`: the paper's headline on the policy the package ships (quadretarget/data,
# licences in its NOTICE.md). Loaded by quadretarget.eval.demo (unknown keys are errors).
case: a1_trot        # the reproduce_cases.yaml case it runs (source, policy, motion, scales),
                     # its policy and motion read from the package's data folder
baseline: true       # also that catalogue's baseline beside it: the same policy run directly
                     # on the target (PyBullet, paper Fig. 4)
duration: 20.0       # s of source motion rolled out after the policy's warm-up (--duration);
                     # the closed loop tracks the whole reference made from it, lead-in and
                     # lead-out included
gait:                # `demo --gait NAME`: a built-in gait instead (and `bench loop`'s trot)
  robot: mini_cheetah
  speed: 0.5         # m/s
  duration: 20.0     # s tracked (--duration: at most this)
  tail: 0.5          # s of gait made past the tracked end: past a reference's end the MPC
                     # would plan on its last phase held forever (two diagonal feet for
                     # 0.46 s), which tipped the robot over in the last 30 ms of the run
