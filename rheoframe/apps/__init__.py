"""Applications built on the library: the command line, the paper's figures and its loop.

Unlike the core, these modules may import the plug-ins (``rheoframe.models``,
``rheoframe.protocols``) at module level: nothing in the core imports them.  ``cli`` (the
``rheoframe`` command), ``figures`` and ``palette`` (the continuum figures), ``paper``,
``paper_data``, ``paper_variants`` and ``finite_size`` (``rheoframe paper``: vertex runs, the
fit and the finite-size study) and the ``fit``, ``sweep`` and ``cache`` sub-commands.
"""
