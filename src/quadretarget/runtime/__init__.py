"""The runtime stage: the receding-horizon closed loop on a simulated target.

:mod:`.loop` (the runner: stand-up, latency model, measured state, recording, fall check),
:mod:`.measure` (the MPC's measured state from the simulator; the controller it talks to is
:class:`quadretarget.core.controller.Controller`), :mod:`.observers` (hooks for progress,
video, snapshots),
:mod:`.experiment` (one run: MPC and simulator built from presets, then the loop).
"""
