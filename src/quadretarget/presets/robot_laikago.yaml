# Simulator settings for laikago (quadretarget.sim.params.SimParams); the robot's own numbers
# (torque limits, armature, joint damping/friction) live in robots.yaml.
foot_friction: 1.0          # robot-floor Coulomb friction (MPC assumes 0.6-0.8, below it)
contact_timeconst: 0.005    # MuJoCo solref time constant, s (stiffer than the 0.02 default)
contact_dampratio: 1.0
elliptic_cone: false
mujoco_dt: 0.001            # s; 2 substeps per 500 Hz control step
pybullet_dt: 0.001          # s
pybullet_solver_iterations: 50
