"""Closed-loop evaluation: the receding-horizon runner, metrics, plots, video and the
``retarget`` / ``demo`` commands (:mod:`.closed_loop`, :mod:`.metrics`, :mod:`.plots`,
:mod:`.video`, :mod:`.commands`, :mod:`.demo`)."""
