"""Declaring a constitutive model and generating its code.

``model`` (the abstract tensorial :class:`~rheoframe.constitutive.model.ConstitutiveModel`),
``fields`` (its state fields and parameters), ``tensor`` (the symbolic algebra a law is
written in), ``derive`` (the law to component ODEs, with sympy), ``unknowns`` and ``layout``
(the integrated unknowns and the flat state vector) and ``codegen`` (the ODEs compiled with
numba and cached on disk).  Nothing here integrates: that is :mod:`rheoframe.solving`.
"""
