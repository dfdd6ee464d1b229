# State estimation (runtime.estimator), used when the control preset's state is
# "estimated". Sensors: a simulated IMU at the base origin and joint encoders, read every
# control tick; standard deviations of white noise and of a constant bias drawn once per
# run (seeded). Orders of a MEMS IMU with its own attitude filter (VectorNav VN-100 class)
# and 14-bit encoders with differentiated velocities.
imu:
  orientation_std: 0.002    # rad, each of yaw pitch roll
  orientation_bias: 0.002   # rad
  gyro_std: 0.002           # rad/s
  gyro_bias: 0.002          # rad/s
  accel_std: 0.05           # m/s^2
  accel_bias: 0.02          # m/s^2
encoder:
  q_std: 0.0005             # rad
  qd_std: 0.02              # rad/s
# noise multiple of the sensors above when the run's perturbations leave it unset
default_noise: 1.0
# The linear Kalman filter over base position, velocity and the four feet (Cheetah-Software
# PositionVelocityEstimator, Bledt et al. IROS 2018): predicted with the IMU acceleration,
# corrected by the stance feet (position and velocity relative to the base from leg
# kinematics, foot height on the ground); swing feet are distrusted by swing_scale, a
# landing foot trusted over trust_time.
kalman:
  process_position: 0.02     # Q scale of the base position (x dt / 20)
  process_velocity: 0.02     # Q scale of the base velocity (x dt 9.8 / 20)
  process_foot: 0.002        # Q scale of a stance foot (x dt)
  sensor_foot_position: 0.001  # R of a foot's position relative to the base
  sensor_foot_velocity: 0.1    # R of the base velocity from a stance foot
  sensor_foot_height: 0.001    # R of a stance foot's height
  swing_scale: 100.0           # Q and R factor of a foot in swing (1 + (1 - trust) x this)
  trust_time: 0.02             # s: a foot's trust ramps from 0 to 1 over its first stance
  # a stance foot sphere rolls: its centre moves at w_calf x r (contact point at rest)
  rolling_feet: true
  # m/s: a stance foot whose kinematics give a base velocity this far from the IMU's
  # prediction is slipping or off the ground; it counts as in swing (0: no gate). A1 trot
  # roll-out retargeted, 21 s, 3 ms lag, velocity error RMS 0 -> 0.15: 0.035 -> 0.0074
  # m/s (0.0074-0.0080 for 0.08-0.25); Laikago pace 0.012. On friction 0.5 with measured
  # lag the Laikago pace fell at 2.5 s and the Mini Cheetah trot at 1.3 s without it, a
  # stance foot off the ground giving 0.4 m/s of error: both hold with it.
  slip_gate: 0.15
