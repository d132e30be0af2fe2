"""Which driver integrates a continuum model under each kind of loading.

:meth:`ConstitutiveModel.respond <rheoframe.constitutive.model.ConstitutiveModel.respond>` looks the
loading's type up in :data:`DRIVERS` (through its bases, so a subclass of a loading uses its
base's driver) and calls the driver with the same arguments: ``driver(model, loading,
times, *, solver, initial, events, stop_at_event) -> Response``.  A new loading is an entry
here and a driver, not an edit of the model.  The drivers import nothing from
:mod:`rheoframe.constitutive.model` (the model imports this table when it first responds).
"""

from __future__ import annotations

from collections.abc import Callable

from rheoframe.flow import Flow, FlowHistory, Loading, ShearStress
from rheoframe.solving.creep import respond_to_stress
from rheoframe.solving.integrate import integrate, integrate_over_history

__all__ = ["DRIVERS", "driver_for"]

#: Loading type -> the function that integrates a continuum model under it.
DRIVERS: dict[type[Loading], Callable] = {
    Flow: integrate,
    FlowHistory: integrate_over_history,
    ShearStress: respond_to_stress,
}


def driver_for(loading: object) -> Callable:
    """The driver of ``loading`` (the first of its type's bases in :data:`DRIVERS`).

    Raises
    ------
    TypeError
        If ``loading`` is not a loading with a driver.
    """
    for cls in type(loading).__mro__:
        if cls in DRIVERS:
            return DRIVERS[cls]
    names = ", ".join(c.__name__ for c in DRIVERS)
    raise TypeError(f"flow must be a loading ({names}), got {loading!r}")
