# Built-in campaign `quadretarget sweep stress [--reference R]`: how much a retarget takes.
# 8 s per case from the reference's start, fixed 3 ms policy lag (so the runs
# are reproducible), the state estimator on. Pushes come after 3 s (the built-in trot is
# at speed then), each at four phases of the stride that follows (phase 0: the first
# touchdown of the first stepping leg at or after 3 s; core.perturb.Push.phase); payloads
# in kg are 10-40 % of the Mini Cheetah's 8.85 kg; extra latency is added to the 3 ms
# lag; sensor noise multiplies the estimator preset's; the height fields have 3 seeds
# each.
name: stress
duration: 8.0
latency: 0.003
axes:
  reference: [trot]
  target: [mini_cheetah]
  sim: [mujoco]
  state: [estimated]
  perturbation:
    - none
    - push: {time: 3.0, dv: [0.25, 0.5, 0.75, 1.0], direction: [0, 45, 90, 135, 180, 225, 270, 315],
             phase: [0.0, 0.25, 0.5, 0.75]}
    - {payload_kg: [0.885, 1.77, 2.655, 3.54]}
    - {friction: [0.3, 0.4, 0.5, 0.7]}
    - {latency: [0.02, 0.04, 0.06]}
    - {motor_strength: [0.8, 0.9]}
    - {imu_noise: [2.0, 4.0], encoder_noise: 2.0, group: sensor_noise}
    - {terrain_rms: [0.01, 0.02, 0.03, 0.04], terrain_seed: [0, 1, 2]}
