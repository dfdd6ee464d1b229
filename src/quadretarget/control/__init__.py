"""The 500 Hz low level: stand-up, Bezier swing under Cartesian PD, stance J^T f, falls.

Modules: :mod:`.settings` (presets ``control_*.yaml``), :mod:`.swing` (swing curves),
:mod:`.lowlevel` (torques: ``LowLevelModel`` + ``LowLevelData``, the ``LowLevelController``
wrapper), :mod:`.fall` (fall detector).
"""
