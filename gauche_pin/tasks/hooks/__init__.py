"""Controller hooks the experiments plug into the hybrid force controller.

* :class:`ContactRecovery` -- the lost-contact search of Figs 2.13-2.14
  (``controller.on_lost_contact``);
* :class:`LineFit` -- the line fitted to recent contact points, whose normal
  is the force direction on straight parts (§2.5; ``contact_direction``);
* :class:`PolygonGuide` -- a polygonal model of a contour as the second
  pass's force direction (§2.6; ``contact_direction``).
"""

from .guide import PolygonGuide
from .linefit import LineFit
from .recovery import ContactRecovery

__all__ = ["ContactRecovery", "LineFit", "PolygonGuide"]
