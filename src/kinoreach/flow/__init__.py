"""Extreme trajectories of the path dynamics (eqs. (10)–(14)).

- :mod:`~kinoreach.flow.backward.backward`: T_b, integrated backward in s with ṡ² as the
  state, exact boundary exits (:func:`integrate_backward`, :class:`ExtremeTrajectory`)
  and the integration options;
- :mod:`~kinoreach.flow.forward`: the forward flow (11) behind one function, in s or
  in time (the trajectories' arcs and the closed loop's phases);
- :mod:`~kinoreach.flow.pieces`: the pieces a boundary of R_ε is made of;
- :mod:`~kinoreach.flow._exact`: the segments where the joints attaining D or A are
  fixed, solved exactly (a linear equation in ṡ² for constant limits).
"""
