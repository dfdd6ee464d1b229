"""Experiments and their evidence: the ``retarget`` / ``demo`` commands (:mod:`.commands`,
:mod:`.demo`) and ``reproduce`` (:mod:`.reproduce` over the case catalogue
:mod:`.catalogue`, the report :mod:`.report`, the README section :mod:`.readme`), plots,
video and snapshots. The closed loop itself is :mod:`quadretarget.runtime`."""
