# What a robot description (quadretarget.robots.description) may leave out, and how the
# robot builder (quadretarget.robots.build) derives it from the URDF. Each derived value is
# reported as a note by `quadretarget robots check`.
# The standing pose: abad at zero, each foot straight under its hip joint, the hip-to-foot
# distance this share of thigh + calf (the Mini Cheetah's (0, -0.8, 1.6): 0.70; the Go2's
# deploy pose: 0.73), the knee bent the way its joint range allows (an unbounded knee:
# behind the hip-foot line, as on the Unitree robots and the Mini Cheetah).
nominal_extension: 0.70
# Torque limit of a joint whose URDF gives no effort: this multiple of the largest standing
# torque of its joint type (a quarter of the robot's weight per foot at the standing pose).
torque_factor: 4.0
