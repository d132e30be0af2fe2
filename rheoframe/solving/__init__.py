"""From a bound problem to a response: the drivers that integrate a continuum model.

``bind`` (a model, a flow and a state to the compiled problem), ``drive`` (which driver
answers each kind of loading), ``integrate`` (rate-controlled runs), ``creep``
(stress-controlled runs), ``step`` (the instantaneous strain step), ``steady`` (steady
states), ``linear`` (the linear response about rest) and ``events`` (crossings a run
locates).  The integrators themselves are :mod:`rheoframe.solvers`.
"""
