"""quadretarget: zero-shot retargeting of learned quadruped locomotion policies.

Pipeline (one subpackage per stage): ``robots`` -> ``source`` (policy roll-outs) ->
``reference`` -> ``hkd`` (hybrid kinodynamic model) + ``solver`` (multi-phase DDP) ->
``mpc`` -> ``control`` (500 Hz low level) -> ``sim`` (MuJoCo / PyBullet) -> ``eval``.
Nothing heavy is imported here.
"""

__version__ = "0.1.0"
