# Worker scaling: 16 cases of the built-in `stress` campaign on the built-in
# trot (Mini Cheetah, MuJoCo, 8 s each, fixed 3 ms lag, estimator on, seeds fixed), run
# with one and with two workers back to back; the results are identical but for the
# timing columns (wall_s, cpu_s, realtime_factor, solve_ms.*):
#   quadretarget sweep docs/sweeps/scaling.yaml --workers 1 --out /tmp/scaling-w1
#   quadretarget sweep docs/sweeps/scaling.yaml --workers 2 --out /tmp/scaling-w2
# (time each one; the command prints its own wall time too, start-up of Python aside),
# then compare the two results.parquet without those columns.
name: scaling
duration: 8.0
latency: 0.003
axes:
  reference: [trot]
  target: [mini_cheetah]
  sim: [mujoco]
  state: [estimated]
  perturbation:
    - none
    - push: {time: 3.0, dv: 0.5, direction: [0, 45, 90, 135, 180, 225, 270, 315]}
    - {payload_kg: [1.77, 3.54]}
    - {friction: 0.4}
    - {latency: 0.04}
    - {motor_strength: 0.8}
    - {imu_noise: 2.0, encoder_noise: 2.0, group: sensor_noise}
    - {terrain_rms: 0.01, terrain_seed: 0}
