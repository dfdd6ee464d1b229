"""Source roll-outs: run a trained motion-imitation policy on its own robot in PyBullet.

Modules: :mod:`.policy` (policy files), :mod:`.motion` (reference clips), :mod:`.env`
(the policy's environment), :mod:`.contacts` (toe contacts, debounce, schedule),
:mod:`.rollout` (the :class:`~quadretarget.source.rollout.Rollout` record and the runner),
:mod:`.baseline` (the A1 policy run directly on the Mini Cheetah). Nothing heavy is
imported here.
"""
