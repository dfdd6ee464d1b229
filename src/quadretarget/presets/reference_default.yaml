# How a policy roll-out becomes a reference for the target (quadretarget.reference.from_rollout,
# RolloutReferenceOptions; the `quadretarget reference` options default to these values).
mpc_preset: mpc_default    # the MPC the reference is built for: its node grid (dt, min_phase_nodes)
dt: null                   # s, reference step; null: the MPC preset's node step
start_time: 0.25           # s of the roll-out dropped at the start (the policy's warm-up)
velocity_scale: auto       # horizontal CoM velocity and stride scale; auto: Froude similarity of the
                           # two robots' legs, capped by the target's reach (reference.scaling;
                           # paper's Laikago pace: 0.5)
time_scale: auto           # reference time / roll-out time; auto: Froude time, sqrt of the
                           # target's over the source's leg length (thigh + calf): a smaller
                           # target steps faster (Laikago pace -> Mini Cheetah x0.88: RMS vx
                           # 0.087 -> 0.075, vy 0.124 -> 0.112, roll 0.043 -> 0.037, 12.8 s)
height_scale: null         # CoM height scale; null: target nominal CoM height / source's
max_height: auto           # m, cap on the CoM height; auto: what the target holds with its knees
                           # bent (reference.scaling); null: none (paper's Laikago pace: 0.28)
debounce_window: 5         # policy steps looked ahead by the contact debounce (paper: 5)
debounce_threshold: 0.5    # on the mean of the window (paper: 0.5)
stand_time: 0.5            # s, lead-in standing still on four feet (0: none)
blend_time: 0.75           # s, source motion blended in after the stand (0: a step)
min_support: 2             # stance legs in the first phase taken from the source
substep_timing: true       # contact changes timed by the 1 kHz raw contacts (false: 30 Hz steps)
restore_stances: true      # 1 kHz contacts >= min_phase the debounce dropped where fewer than two
                           # legs stand are stances again (A1 pace_03: 0.36 s "flights" of the
                           # debounce, 73 ms at most in the 1 kHz contacts)
min_phase: null            # s, shorter contact phases are merged (0: no clean-up); null: the
                           # MPC preset's min_phase_nodes node steps
max_leg_extension: 0.95    # hip-to-foot distance / (thigh + calf) allowed in stance
max_single_stance: 0.1     # s, one-leg phases up to this long join the neighbour with more legs
blend_out_time: 0.75       # s, lead-out: the motion blended out to stepping in place (reference.leadout)
end_stand_time: 1.0        # s, lead-out: the final four-leg stand held (0: no lead-out)
balance_time: 0.3          # s after the blend-in: over the stand, the blend and this long the
                           # horizontal CoM is made balanceable (its zero-moment point on each
                           # phase's support: a pace's sway, reference.balance) and joins the
                           # reference's (0: as blended)
# The legs kept apart (reference.apart): footholds and swing feet of the front legs and
# of the hind legs at least leg_gap x the pair's nominal lateral foot spacing apart, in the
# heading frame (the MPC's legs' distance constraint's ratio); null: as the source did them
# (a source simulated without self-collision crosses its legs: the A1 left turn's swing
# feet come within 7.8 cm of the other front foot at 46 % of its nodes, 6.7 cm across).
leg_gap: 0.25
# Stance-foot slip in the roll-out (reference.slip): a stance foot faster than this, m/s
# (horizontal, the roll-out's toe centre between policy steps, inside the raw contact), is
# reported per leg and interval and the reference is built to track through it; null: not
# looked for.
slip_speed: 0.4
# Where a stance foot slips, the reference's yaw rate may be held to slip_yaw_rate, rad/s,
# the yaw the source turned beyond it made up after the slip (reference.slip: a target on
# fixed feet turning as fast as the source did on sliding ones sweeps a front foot under
# the body into the other front leg). Off (null): measured on the A1 left turn (MuJoCo,
# self-collision on, 3 ms lag), held to 1.2 / 1.6 / 2.0 rad/s the target fell at 2.1 / 8.2
# / 12.0 s (its body behind the turn the footholds were made for), with the source's yaw
# it holds the whole reference; the legs kept apart (leg_gap) are what the slides need.
slip_yaw_rate: null
# Experimental, off: the authors' post-processing of their A1 trot (no roll/pitch, lateral
# sway or bounce; one CoM height). Not used by any shipped experiment.
level_body: false
# The stance feet's sideways spread: target (the target's own nominal footprint, plus the
# source's lateral deviations) or source (the source's spread x the height scale: each
# support line stands where it stood under the source's CoM, relative to its height, so a
# pace's sway is one the target can balance). Whole references, fixed 3 ms lag, RMS vy
# target -> source: Laikago pace onto the Go2 0.116 -> 0.072, onto the A1 0.109 -> 0.069,
# onto the Mini Cheetah 0.082 -> 0.068; the trots within 0.008, the A1 left turn onto the
# Mini Cheetah vy 0.088 -> 0.079, pitch 0.051 -> 0.058.
stance_width: source
