"""References for the MPC: contact schedule + state trajectory for a target robot.

Read from a policy roll-out (:mod:`.from_rollout`), the original CSV format
(:mod:`.csv_format`) or the built-in gait generator (:mod:`.gait`).
"""

from quadretarget.reference.loading import load_reference
from quadretarget.reference.types import ContactSchedule, Reference

__all__ = ["ContactSchedule", "Reference", "load_reference"]
