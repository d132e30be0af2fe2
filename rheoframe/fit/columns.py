"""Named 1-D columns of any result, as the fit layer reads them.

A result is plain data (:class:`~rheoframe.analysis.response.Response`,
:class:`~rheoframe.analysis.response.FlowCurveResponse`, a sweep's moduli, ...).  Whatever its type,
the fit compares data columns with ``result_columns(result)[name]``: the result's own
columns (tensors flattened as ``<name>_xx``, ``_xy``, ``_yy``) plus ``shear_stress`` and
``first_normal_stress_difference`` wherever a stress tensor exists.
"""

from __future__ import annotations

import numpy as np

__all__ = ["AXES", "result_columns"]

#: Independent variables a data set can be tabulated against.
AXES = ("strain", "time", "rate", "frequency", "amplitude")


def result_columns(result) -> dict[str, np.ndarray]:
    """Every scalar column of ``result`` by name, as float arrays of shape ``(n,)``.

    Parameters
    ----------
    result : object with ``columns()``
        Any rheoframe result.

    Returns
    -------
    dict of str to ndarray
        The result's columns, plus ``shear_stress`` (``stress_xy``) and
        ``first_normal_stress_difference`` (``stress_xx - stress_yy``) where a stress exists.
    """
    cols = {k: np.asarray(v, dtype=float) for k, v in result.columns().items()}
    if "stress_xy" in cols:
        cols.setdefault("shear_stress", cols["stress_xy"])
        cols.setdefault("first_normal_stress_difference", cols["stress_xx"] - cols["stress_yy"])
    return cols
