"""The core data layer: the typed data that passes between the pipeline's stages.

Every other stage depends on ``core``; ``core`` depends on nothing of the package but
its shared utilities (errors, file I/O, spatial maths) and, inside two functions, the
robot description (forward kinematics). Units and frames are stated on each type.

Modules: :mod:`.state` (the 24-entry HKD state and control layout), :mod:`.measure` (the
HKD state from measurements), :mod:`.schedule` (:class:`ContactSchedule`),
:mod:`.reference` (:class:`Reference`, ``.npz``), :mod:`.csv_format` (the original
controller's CSV pair), :mod:`.contacts` (debounce, gait classification), :mod:`.rollout`
(:class:`Rollout`, ``.npz``), :mod:`.status` (:class:`SolveStatus`), :mod:`.plan`
(:class:`Plan`), :mod:`.controller` (the :class:`Controller` protocol). Nothing is
imported here: import from the modules.
"""
