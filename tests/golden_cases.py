"""The two golden closed-loop runs (4 s, MuJoCo, fixed 3 ms lag) and the log fields kept.

Shared by ``golden/record.py`` (which wrote ``golden/*.npz`` before the architecture
redesign) and ``test_golden.py`` (which asserts that the current code reproduces them).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

DURATION = 4.0  # s
LATENCY = 0.003  # s, fixed policy lag
STRIDE = 5  # every 5th control tick is stored
TICK_FIELDS = ("time", "com", "com_vel", "eul", "omega", "base_pos", "q", "qd", "tau",
               "foot_contact", "stance", "ref_state", "plan_age")
REPLAN_FIELDS = ("replan_time", "solve_ok")
SCALARS = ("fell", "survived_s", "sim_s")


def _reference(name: str, shared: Path):
    from quadretarget.reference.gait import make_gait
    from quadretarget.robots import get_robot

    target = get_robot("mini_cheetah")
    if name == "builtin_trot":
        return make_gait(target, "trot", speed=0.5, duration=DURATION + 1.0)
    from quadretarget.reference.from_rollout import from_rollout, reference_options
    from quadretarget.source.rollout import run_rollout

    data = shared / "data"
    # the options as they were when the logs were recorded (the size adaptation's "auto"
    # came later): unscaled velocities, the nominal-height ratio, no cap
    # (and the legs kept apart and the slips' yaw came later too)
    opts = reference_options(velocity_scale=1.0, height_scale=None, max_height=None,
                             time_scale=1.0, balance_time=0.0, restore_stances=False,
                             leg_gap=None, slip_yaw_rate=None, stance_width="target")
    steps = int(np.ceil((opts.start_time + DURATION + 2.0) / (1.0 / 30.0)))
    ro = run_rollout(data / "policies/A1/trot02.zip", data / "motions/A1/trot.txt", "a1",
                     steps, progress=False)
    return from_rollout(ro, target, opts)


def run_case(name: str, shared: Path) -> dict[str, np.ndarray]:
    """The stored arrays of golden run ``name`` with the code as it is now."""
    from quadretarget.control.settings import load_control_settings
    from quadretarget.mpc import HKDMPC, load_mpc_settings
    from quadretarget.robots import get_robot
    from quadretarget.runtime.loop import run_closed_loop
    from quadretarget.sim import make_simulator

    ref = _reference(name, shared)
    robot = get_robot("mini_cheetah")
    # as when the logs were recorded: no latency compensation, no load estimation (later),
    # the true state (no estimator)
    base = load_control_settings()
    settings = dataclasses.replace(
        base, latency_compensation=False, plan_feedback=False, state="true",
        load=dataclasses.replace(base.load, enabled=False),
        velocity_integral=dataclasses.replace(base.velocity_integral, enabled=False),
        attitude_integral=dataclasses.replace(base.attitude_integral, enabled=False),
        swing=dataclasses.replace(base.swing, rough_gain=0.0),  # later: rough ground,
        recovery=dataclasses.replace(base.recovery, enabled=False))  # the recovery
    # the force reference as then: no horizontal part (force_reference came later); the
    # lateral velocity weight and the friction cone as then
    mpc_settings = load_mpc_settings(settings.mpc_preset)
    weights = dataclasses.replace(mpc_settings.weights,
                                  vel=(mpc_settings.weights.vel[0], 1.0,
                                       mpc_settings.weights.vel[2]))
    # (and no legs' distance constraint: it came later)
    constraints = dataclasses.replace(
        mpc_settings.constraints, friction_mu=0.6,
        leg_gap=dataclasses.replace(mpc_settings.constraints.leg_gap, enabled=False))
    mpc = HKDMPC(robot, ref, dataclasses.replace(mpc_settings, force_reference="static",
                                                 weights=weights, constraints=constraints))
    # the legs' self-collision came later (the paper's simulation: none)
    sim = make_simulator("mujoco", robot, control_dt=settings.control_dt, self_collision=False)
    try:
        log = run_closed_loop(robot, ref, sim, mpc, settings, duration=DURATION,
                              latency=LATENCY)
    finally:
        sim.close()
    out = {f: np.asarray(getattr(log, f))[::STRIDE] for f in TICK_FIELDS}
    out.update({f: np.asarray(getattr(log, f)) for f in REPLAN_FIELDS})
    out.update({f: np.asarray(getattr(log, f)) for f in SCALARS})
    return out


# --------------------------------------------------------------------------- defaults
# Two more golden runs with every default of the closed loop as it is without the
# simulators' leg self-collision and the controller's leg avoidance (recorded by
# golden/record.py --defaults with the code of main at 3dde69e, which has neither; recorded
# again whenever main's defaults move): the built-in trot and the A1 left turn roll-out (its fast
# yaw change near 1 s of roll-out time is in the 4 s), default control, MPC and reference
# presets, MuJoCo, fixed 3 ms lag. ``adjust`` (settings -> settings) is applied to the
# control settings (the paper's setting, ``--self-collision off``, in test_golden.py).
DEFAULT_CASES = ("defaults_builtin_trot", "defaults_a1_left_turn")


def _default_reference(name: str, shared: Path, settings=None):
    """The reference of default golden run ``name``: from a roll-out with the reference
    options ``retarget --policy`` takes for the closed loop's ``settings`` (None: the
    preset's options)."""
    from quadretarget.reference.gait import make_gait
    from quadretarget.robots import get_robot

    target = get_robot("mini_cheetah")
    if name == "defaults_builtin_trot":
        return make_gait(target, "trot", speed=0.5, duration=DURATION + 1.0)
    from quadretarget.reference.from_rollout import from_rollout, reference_options
    from quadretarget.source.rollout import run_rollout

    data = shared / "data"
    steps = int(np.ceil((0.25 + DURATION + 2.0) / (1.0 / 30.0)))
    ro = run_rollout(data / "policies/A1/left_turn_01.zip", data / "motions/A1/left_turn0.txt",
                     "a1", steps, progress=False)
    opts = reference_options()
    if settings is not None:
        from quadretarget.eval.commands import reference_options_for

        opts = reference_options_for(settings, opts)
    return from_rollout(ro, target, opts)


def run_default_case(name: str, shared: Path, adjust=None) -> dict[str, np.ndarray]:
    """The stored arrays of default golden run ``name`` with the code as it is now."""
    from quadretarget.control.settings import load_control_settings
    from quadretarget.robots import get_robot
    from quadretarget.runtime.experiment import run

    robot = get_robot("mini_cheetah")
    settings = load_control_settings()
    if adjust is not None:
        settings = adjust(settings)
    ref = _default_reference(name, shared, settings if adjust is not None else None)
    log = run(robot, ref, settings, sim_kind="mujoco", duration=DURATION, latency=LATENCY)
    out = {f: np.asarray(getattr(log, f))[::STRIDE] for f in TICK_FIELDS}
    out.update({f: np.asarray(getattr(log, f)) for f in REPLAN_FIELDS})
    out.update({f: np.asarray(getattr(log, f)) for f in SCALARS})
    return out
