# Robot registry presets: which URDF (in pybullet_data), the foot links (legs FR, FL, HR, HL),
# and the few numbers a URDF does not carry. Masses, inertias, link lengths, axes and the
# URDF's own limits are read from the URDF itself (quadretarget.robots.registry).
# nominal_q: the standing pose, canonical convention (abad +x, hip/knee about -y, 0 = leg
#   straight down), rad per leg (abad, hip, knee).
# torque_limits, armature, joint_damping, joint_friction: per joint (abad, hip, knee), used
#   where the URDF lacks them (torque_limits) or always (armature, damping, friction).
a1:
  urdf: a1/a1.urdf
  foot_links: [FR_toe, FL_toe, RR_toe, RL_toe]
  # motion_imitation A1 init pose [0, 0.9, -1.8] (URDF) -> canonical
  nominal_q: [0.0, -0.9, 1.8]
  torque_limits: null          # URDF efforts 20 / 55 / 55 N m
  armature: [0.0, 0.0, 0.0]
  joint_damping: [0.0, 0.0, 0.0]
  joint_friction: [0.0, 0.0, 0.0]
laikago:
  urdf: laikago/laikago_toes_zup.urdf
  foot_links: [toeFR, toeFL, toeRR, toeRL]
  # motion_imitation Laikago init pose [0, 0.67, -1.25] in motor convention
  nominal_q: [0.0, -0.67, 1.25]
  torque_limits: null          # URDF efforts 100 N m
  armature: [0.0, 0.0, 0.0]
  joint_damping: [0.0, 0.0, 0.0]
  joint_friction: [0.0, 0.0, 0.0]
mini_cheetah:
  urdf: mini_cheetah/mini_cheetah.urdf
  foot_links: [toe_fr, toe_fl, toe_hr, toe_hl]
  nominal_q: [0.0, -0.8, 1.6]
  # MIT Cheetah-Software dynamics model (shared/facts/hkd-mpc.md, "Mini Cheetah hardware
  # numbers"): 3 N m rotor torque x gear ratios 6 / 6 / 9.33; rotor inertia 63e-6 kg m^2
  # reflected (x ratio^2); joint damping 0.01 N m s; dry friction 0.2 N m.
  torque_limits: [18.0, 18.0, 28.0]
  armature: [0.0023, 0.0023, 0.0055]
  joint_damping: [0.01, 0.01, 0.01]
  joint_friction: [0.2, 0.2, 0.2]
aliengo:
  urdf: aliengo/aliengo.urdf
  foot_links: [FR_toe, FL_toe, RR_toe, RL_toe]
  nominal_q: [0.0, -0.8, 1.6]
  torque_limits: null          # URDF efforts 44.4 N m
  armature: [0.0, 0.0, 0.0]
  joint_damping: [0.0, 0.0, 0.0]
  joint_friction: [0.0, 0.0, 0.0]
