# Robustness campaign, sized for a 2-core machine: a subset of the built-in
# `stress` campaign (src/quadretarget/presets/sweep_stress.yaml: 8 push directions, 10 %
# payload steps, 3 terrain seeds) on the built-in trot and on the authors' A1 trot CSV.
# Mini Cheetah, MuJoCo, 8 s per case, fixed 3 ms lag, state estimator on. Its output is
# docs/sweeps/robustness/ (summary.md, survival.png, rms.png, results.parquet):
#   quadretarget sweep docs/sweeps/robustness.yaml --workers 2 --out docs/sweeps/robustness
# Paths are relative to this file's folder (the shared data next to the repository).
name: robustness
duration: 8.0
latency: 0.003
axes:
  reference: [trot, ../../../shared/data/references/hkd_csv/trot_a1]
  target: [mini_cheetah]
  sim: [mujoco]
  state: [estimated]
  perturbation:
    - none
    - push: {time: 3.0, dv: [0.25, 0.5, 0.75, 1.0], direction: [0, 90, 180, 270]}
    - {payload_kg: [1.77, 2.655, 3.54]}
    - {friction: [0.3, 0.4, 0.5]}
    - {latency: [0.02, 0.04, 0.06]}
    - {motor_strength: 0.8}
    - {imu_noise: 2.0, encoder_noise: 2.0, group: sensor_noise}
    - {terrain_rms: [0.01, 0.02], terrain_seed: 0}
