"""
Figures, drawn on Agg-canvas matplotlib figures (no display, no pyplot state).

- :mod:`.figures`: the a* map (Fig. 5) and the sensitivity curves (Fig. 9) of ``ascurve``.
- :mod:`.traces`: base acceleration and tip vibration of moves (Fig. 12/13), one panel for
  ``ascurve demo`` and ``ascurve analyze --png``.
"""
