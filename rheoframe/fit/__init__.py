"""Fit any constitutive model to any number of data sets.

A :class:`Dataset` is a protocol plus observed columns (any result field) with optional
standard errors; :class:`FitProblem` says which parameters vary and which are fixed,
globally or per data set; :func:`fit` solves the bounded least-squares problem and returns
a :class:`FitResult` (values, errors, covariance, correlations, reduced chi-square,
residuals, degenerate directions)::

    import rheoframe.fit as rff
    data = [rff.load_dataset("startup_3.60.csv", "Startup", settings={"rate": 1e-3},
                             fixed={"p0": 3.6})]
    result = rff.fit(rff.FitProblem("TissueModel", data, vary=["alpha", "beta"]))
    print(result.report())

``rheoframe fit SPEC.toml --out DIR`` does the same from a TOML spec (:mod:`.spec`).
"""

from rheoframe.fit.columns import result_columns
from rheoframe.fit.data import (
           from_frame,
           from_result,
           from_store,
           load_dataset,
           read_table,
           relative_errors,
)
from rheoframe.fit.dataset import Dataset
from rheoframe.fit.mapping import SCALES
from rheoframe.fit.problem import FitProblem, model_class
from rheoframe.fit.report import FitResult
from rheoframe.fit.solve import fit

__all__ = ["Dataset", "FitProblem", "FitResult", "fit", "read_table", "from_frame",
           "load_dataset", "from_result", "from_store", "result_columns", "model_class",
           "SCALES", "relative_errors"]
