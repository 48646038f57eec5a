"""Matplotlib figures of result objects; library code never calls ``plt.show()``.

Every result's ``.plot()`` draws and returns figures and writes nothing;
:func:`save` writes them (:mod:`platoonlab.plot.files`).
"""

from platoonlab.plot.files import save

__all__ = ["save"]
