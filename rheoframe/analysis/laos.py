"""Model-agnostic analysis of strain-controlled oscillatory shear (SAOS and LAOS).

Input is any record ``(time, strain, stress)`` of an oscillation ``gamma(t) = g0 sin(w t)``,
measured or simulated, on any (possibly non-uniform) time grid.  The analysis

1. finds the angular frequency ``w`` (given, or fitted to the strain signal),
2. keeps the last whole number ``N`` of periods of the record and resamples strain and stress
   onto a uniform grid of ``P`` points per period (``M = N P`` points ending on the last
   sample), so that harmonic ``n`` falls exactly on FFT bin ``n N`` (coherent sampling, no
   leakage),
3. takes the FFT, references every harmonic to the phase of the strain's first harmonic and
   returns the Fourier moduli ``G'_n``, ``G''_n``, the Chebyshev coefficients ``e_n``, ``v_n``
   and the Lissajous-Bowditch moduli of Ewoldt, Hosoi & McKinley, J. Rheol. 52, 1427 (2008).

Conventions (Ewoldt et al. 2008, eqs. 2-5 and 14-15), with ``x = gamma/g0 = sin(w t)`` and
``y = gd/gd0 = cos(w t)``, ``gd0 = g0 w``::

    sigma(t) = g0 sum_n [G'_n sin(n w t) + G''_n cos(n w t)]
             = g0 sum_odd e_n T_n(x) + gd0 sum_odd v_n T_n(y)
    e_n = G'_n (-1)^((n-1)/2)        v_n = G''_n / w
    G'_M   = d sigma / d gamma  at gamma = 0   = sum_odd n e_n (-1)^((n-1)/2) = sum_odd n G'_n
    G'_L   = sigma / gamma      at gamma = g0  = sum_odd e_n
    eta'_M = d sigma / d gd     at gd = 0      = sum_odd n v_n (-1)^((n-1)/2)
    eta'_L = sigma / gd         at gd = gd0    = sum_odd v_n
    S = (G'_L - G'_M) / G'_L     T = (eta'_L - eta'_M) / eta'_L

The four Lissajous moduli are tangents and secants of the elastic and viscous projections
(``sum e_n T_n(x)`` and ``sum v_n T_n(y)``).  For a response with odd harmonics only they equal
the tangent and secant of the full Lissajous curve, because ``T_n(0) = 0`` for odd ``n`` and the
curve's other variable is stationary at those points.  Even harmonics (which break the
symmetry ``sigma(-gamma, -gd) = -sigma(gamma, gd)``) are reported as a diagnostic but do not
enter the Chebyshev coefficients or the Lissajous moduli.

Resampling uses a quintic interpolating B-spline (:func:`scipy.interpolate.make_interp_spline`,
``k = 5``) through the samples in the window.  When the input grid is already uniform with an
integer number of points per period and the record ends on a grid point, the resampling grid
coincides with the input samples and the spline returns them to rounding error, and so are the
harmonics (worst measured error ``2e-15`` relative to the fundamental).  On a non-uniform or
non-coherent grid the interpolation error is ``O((2 pi n / P)^6)`` for harmonic ``n``; with 200
samples per period (30 % random jitter) and harmonics up to the fifth it is ~``6e-11``
relative to the fundamental, ``3e-9`` at 100 and ``2e-7`` at 50 samples per period (tested
bound: ``1e-9`` at 200, ``tests/test_laos.py``).  Interpolation passes the samples through
unchanged, noise included; on a near-uniform grid (jitter up to a fraction of the spacing) noise
is not amplified, but samples much closer together than the typical spacing (e.g. sorted random
times) amplify noise badly: bin or average such records first, and watch ``residual``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from scipy.interpolate import make_interp_spline
from scipy.optimize import least_squares

__all__ = ["OscillationAnalysis", "analyse_oscillation"]

_SPLINE_DEGREE = 5
# Relative slack when counting whole periods, so that a record of exactly N periods whose
# duration is rounded down by floating point still counts as N periods.
_CYCLE_SLACK = 1e-9
# |G'_L| (or w |eta'_L|) below this fraction of |G*_1| makes S (or T) undefined.
_NEGLIGIBLE = 1e-12


@dataclass(frozen=True, eq=False)
class OscillationAnalysis:
    """Harmonic, Chebyshev and Lissajous-Bowditch analysis of one oscillatory record.

    Stress units are those of the input stress (written ``Pa`` here), time units those of the
    input time (``s`` here); strain is dimensionless.  Arrays indexed by harmonic order have
    shape ``(n_harmonics,)`` and hold orders ``1, 2, ..., n_harmonics``; arrays indexed by
    Chebyshev order have shape ``(n_odd,)``, ``n_odd = (n_harmonics + 1) // 2``, and hold orders
    ``1, 3, 5, ...``.

    Attributes
    ----------
    frequency : float
        Angular frequency ``w`` of the strain, rad/s.
    amplitude : float
        Strain amplitude ``g0`` used to normalise the stress (given, or the amplitude of the
        strain's first harmonic).
    cycles : int
        Number ``N`` of whole periods analysed (the last ``N`` periods of the record).
    points_per_cycle : int
        Number ``P`` of uniform resampling points per period: the input's median number of
        samples per period, rounded, and at least ``2 n_harmonics + 2`` (Nyquist).
    n_points : int
        Number ``M = N P`` of points entering the FFT.
    window : tuple of float
        ``(t_start, t_end)`` of the analysed window, s: ``t_end`` is the last sample and
        ``t_end - t_start = N 2 pi / w``.  The FFT grid is ``t_start + j 2 pi / (w P)``,
        ``j = 1..M``, all within the record.
    harmonics : ndarray of int, shape (n_harmonics,)
        Harmonic orders ``1, 2, ..., n_harmonics``.
    storage_harmonics : ndarray, shape (n_harmonics,)
        ``G'_n``, Pa: in-phase (``sin(n w t)``) Fourier coefficient of the stress over ``g0``.
    loss_harmonics : ndarray, shape (n_harmonics,)
        ``G''_n``, Pa: out-of-phase (``cos(n w t)``) Fourier coefficient of the stress over
        ``g0``.
    intensity_ratios : ndarray, shape (n_harmonics,)
        ``I_n / I_1`` with ``I_n = g0 |G'_n + i G''_n|`` the amplitude of harmonic ``n``
        (dimensionless; the first entry is 1).
    chebyshev_orders : ndarray of int, shape (n_odd,)
        Odd orders ``1, 3, 5, ...`` of the Chebyshev coefficients.
    elastic_coefficients : ndarray, shape (n_odd,)
        ``e_n = G'_n (-1)^((n-1)/2)``, Pa.
    viscous_coefficients : ndarray, shape (n_odd,)
        ``v_n = G''_n / w``, Pa s.
    minimum_strain_modulus : float
        ``G'_M = sum_odd n G'_n``, Pa.
    large_strain_modulus : float
        ``G'_L = sum_odd e_n``, Pa.
    minimum_rate_viscosity : float
        ``eta'_M = sum_odd n v_n (-1)^((n-1)/2)``, Pa s.
    large_rate_viscosity : float
        ``eta'_L = sum_odd v_n``, Pa s.
    residual : float
        Relative rms of the mean-free resampled stress not carried by harmonics
        ``1..n_harmonics`` (noise, drift between cycles, higher harmonics); dimensionless.
    """

    frequency: float
    amplitude: float
    cycles: int
    points_per_cycle: int
    n_points: int
    window: tuple[float, float]
    harmonics: np.ndarray
    storage_harmonics: np.ndarray
    loss_harmonics: np.ndarray
    intensity_ratios: np.ndarray
    chebyshev_orders: np.ndarray
    elastic_coefficients: np.ndarray
    viscous_coefficients: np.ndarray
    minimum_strain_modulus: float
    large_strain_modulus: float
    minimum_rate_viscosity: float
    large_rate_viscosity: float
    residual: float

    @property
    def storage_modulus(self) -> float:
        """First-harmonic storage modulus ``G' = G'_1``, Pa."""
        return float(self.storage_harmonics[0])

    @property
    def loss_modulus(self) -> float:
        """First-harmonic loss modulus ``G'' = G''_1``, Pa."""
        return float(self.loss_harmonics[0])

    @property
    def rate_amplitude(self) -> float:
        """Shear-rate amplitude ``gd0 = g0 w``, 1/s."""
        return self.amplitude * self.frequency

    @property
    def odd_intensity_ratios(self) -> np.ndarray:
        """``I_n / I_1`` for ``n = 3, 5, ...``, shape ``(n_odd - 1,)``."""
        return self.intensity_ratios[2::2]

    @property
    def even_harmonic_ratio(self) -> float:
        """``sqrt(sum_even I_n^2) / I_1``: size of the even harmonics, dimensionless.

        Zero for a response with the symmetry ``sigma(-gamma, -gd) = -sigma(gamma, gd)``;
        a non-zero value flags transients, wall slip, secondary flows or instrument artefacts.
        """
        return float(np.sqrt(np.sum(self.intensity_ratios[1::2] ** 2)))

    @property
    def stiffening_ratio(self) -> float:
        """``S = (G'_L - G'_M) / G'_L``; ``S > 0`` is intracycle strain stiffening.

        NaN when ``|G'_L| <= 1e-12 |G'_1 + i G''_1|`` (no elastic response, to rounding).
        """
        return _ratio(self.large_strain_modulus, self.minimum_strain_modulus, self._modulus_scale)

    @property
    def thickening_ratio(self) -> float:
        """``T = (eta'_L - eta'_M) / eta'_L``; ``T > 0`` is intracycle shear thickening.

        NaN when ``|eta'_L| <= 1e-12 |G'_1 + i G''_1| / w`` (no viscous response, to rounding).
        """
        return _ratio(
            self.large_rate_viscosity,
            self.minimum_rate_viscosity,
            self._modulus_scale / self.frequency,
        )

    @property
    def _modulus_scale(self) -> float:
        return float(np.hypot(self.storage_harmonics[0], self.loss_harmonics[0]))


def _ratio(large: float, minimum: float, scale: float) -> float:
    """``(large - minimum) / large``, NaN where ``|large|`` is at rounding level of ``scale``."""
    if abs(large) <= _NEGLIGIBLE * scale:
        return float("nan")
    return (large - minimum) / large


def analyse_oscillation(
    time: ArrayLike,
    strain: ArrayLike,
    stress: ArrayLike,
    frequency: float | None = None,
    amplitude: float | None = None,
    n_harmonics: int = 15,
) -> OscillationAnalysis:
    """Fourier, Chebyshev and Lissajous-Bowditch analysis of a strain-controlled oscillation.

    Parameters
    ----------
    time : array_like, shape (m,)
        Sample times, s; strictly increasing, any spacing.
    strain : array_like, shape (m,)
        Shear strain ``gamma(t) ~ g0 sin(w t + phi)`` (dimensionless).  Its first harmonic
        sets the phase reference, so the record may start at any phase; a constant offset is
        ignored.
    stress : array_like, shape (m,)
        Shear stress, Pa.
    frequency : float, optional
        Angular frequency ``w``, rad/s.  If omitted it is estimated from the strain by a
        threshold-crossing estimate refined by a nonlinear least-squares sinusoid fit.
    amplitude : float, optional
        Strain amplitude ``g0`` used to normalise the moduli.  Defaults to the amplitude of the
        first harmonic of the strain.
    n_harmonics : int, default 15
        Highest harmonic order analysed.

    Returns
    -------
    OscillationAnalysis
        Moduli, harmonic intensities, Chebyshev coefficients and Lissajous moduli computed over
        the last whole number of periods of the record.

    Raises
    ------
    ValueError
        If the arrays are not 1-D of equal length, contain NaN or inf, ``time`` is not strictly
        increasing, the record spans less than one full period, the strain (or ``amplitude``)
        is zero, or ``frequency`` / ``n_harmonics`` are not positive.
    """
    t, gamma, sigma = _validated_arrays(time, strain, stress)
    if isinstance(n_harmonics, bool) or not isinstance(n_harmonics, (int, np.integer)):
        raise ValueError(f"n_harmonics must be a positive integer, got {n_harmonics!r}")
    if n_harmonics < 1:
        raise ValueError(f"n_harmonics must be a positive integer, got {n_harmonics}")
    if np.ptp(gamma) == 0.0:
        raise ValueError("strain has zero amplitude (it is constant); an oscillation is required")
    if amplitude is not None and not (np.isfinite(amplitude) and amplitude > 0):
        raise ValueError(f"amplitude must be a positive finite number, got {amplitude!r}")
    if frequency is None:
        w = _estimate_frequency(t, gamma)
    elif np.isfinite(frequency) and frequency > 0:
        w = float(frequency)
    else:
        raise ValueError(
            f"frequency must be a positive finite number (rad/time), got {frequency!r}"
        )

    period = 2.0 * np.pi / w
    duration = t[-1] - t[0]
    native = round(period / np.median(np.diff(t)))
    points = max(native, 2 * n_harmonics + 2)
    step = period / points
    cycles = int(np.floor((duration + step) / period * (1.0 + _CYCLE_SLACK)))
    if cycles < 1:
        raise ValueError(
            f"time spans {duration / period:.3g} periods of frequency {w:.6g} rad/time; "
            "at least one full period is required"
        )
    n_points = cycles * points
    # Uniform grid of whole periods ending on the last sample (end point of the window excluded).
    grid = t[-1] - step * np.arange(n_points - 1, -1, -1)
    g_grid, s_grid = _resample(t, np.stack([gamma, sigma], axis=-1), grid)

    g_fft = np.fft.rfft(g_grid) * (2.0 / n_points)
    s_fft = np.fft.rfft(s_grid) * (2.0 / n_points)
    strain_first = g_fft[cycles]
    g0_measured = abs(strain_first)
    if g0_measured == 0.0:
        raise ValueError(f"strain has no component at the analysis frequency {w:.6g} rad/time")
    g0 = float(g0_measured) if amplitude is None else float(amplitude)
    # strain ~ g0 sin(theta), theta = w t + phi; exp(i theta) at the first grid point:
    start_phase = 1j * strain_first / g0_measured

    orders = np.arange(1, n_harmonics + 1)
    # Complex harmonic amplitudes referenced to the strain phase: b_n - i a_n for
    # sigma = sum a_n sin(n theta) + b_n cos(n theta).
    referenced = s_fft[orders * cycles] * np.conj(start_phase) ** orders
    storage = -referenced.imag / g0
    loss = referenced.real / g0
    magnitudes = np.abs(referenced)
    intensity = magnitudes / magnitudes[0] if magnitudes[0] > 0 else np.full(n_harmonics, np.nan)

    odd = orders[::2]
    signs = (-1.0) ** ((odd - 1) // 2)
    e = storage[::2] * signs
    v = loss[::2] / w

    weights = np.full(s_fft.shape, 2.0)
    weights[0] = 0.0
    if n_points % 2 == 0:
        weights[-1] = 1.0
    power = weights * np.abs(s_fft) ** 2
    total = power.sum()
    power[orders * cycles] = 0.0
    residual = float(np.sqrt(power.sum() / total)) if total > 0 else 0.0

    return OscillationAnalysis(
        frequency=w,
        amplitude=g0,
        cycles=cycles,
        points_per_cycle=points,
        n_points=n_points,
        window=(float(t[-1] - cycles * period), float(t[-1])),
        harmonics=orders,
        storage_harmonics=storage,
        loss_harmonics=loss,
        intensity_ratios=intensity,
        chebyshev_orders=odd,
        elastic_coefficients=e,
        viscous_coefficients=v,
        minimum_strain_modulus=float(np.sum(odd * e * signs)),
        large_strain_modulus=float(np.sum(e)),
        minimum_rate_viscosity=float(np.sum(odd * v * signs)),
        large_rate_viscosity=float(np.sum(v)),
        residual=residual,
    )


def _validated_arrays(
    time: ArrayLike, strain: ArrayLike, stress: ArrayLike
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    arrays = {}
    for name, values in (("time", time), ("strain", strain), ("stress", stress)):
        array = np.asarray(values, dtype=float)
        if array.ndim != 1:
            raise ValueError(f"{name} must be a 1-D array, got shape {array.shape}")
        arrays[name] = array
    shapes = {name: array.shape for name, array in arrays.items()}
    if len(set(shapes.values())) != 1:
        raise ValueError(f"time, strain and stress must have the same shape, got {shapes}")
    if arrays["time"].size < _SPLINE_DEGREE + 1:
        raise ValueError(
            f"time, strain and stress need at least {_SPLINE_DEGREE + 1} samples, "
            f"got {arrays['time'].size}"
        )
    for name, array in arrays.items():
        bad = np.flatnonzero(~np.isfinite(array))
        if bad.size:
            raise ValueError(
                f"{name} must be finite; it has {bad.size} NaN/inf value(s), first at index "
                f"{bad[0]}"
            )
    steps = np.diff(arrays["time"])
    if np.any(steps <= 0):
        index = int(np.flatnonzero(steps <= 0)[0])
        raise ValueError(
            f"time must be strictly increasing; time[{index + 1}] = {arrays['time'][index + 1]!r}"
            f" <= time[{index}] = {arrays['time'][index]!r}"
        )
    return arrays["time"], arrays["strain"], arrays["stress"]


def _resample(t: np.ndarray, values: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """Quintic-spline interpolation of ``values`` (shape ``(m, k)``) onto ``grid``.

    Only the samples covering ``grid`` (plus a margin of spline support) enter the spline.
    Returns an array of shape ``(k, len(grid))``.
    """
    margin = _SPLINE_DEGREE + 1
    first = max(int(np.searchsorted(t, grid[0], side="right")) - 1 - margin, 0)
    spline = make_interp_spline(t[first:], values[first:], k=_SPLINE_DEGREE)
    return spline(grid).T


def _estimate_frequency(t: np.ndarray, gamma: np.ndarray) -> float:
    """Angular frequency of a sinusoidal ``gamma(t)``.

    A Schmitt-trigger estimate (alternating up-crossings of ``+A/2`` and down-crossings of
    ``-A/2`` about the mid-range, which are half a period apart for a sinusoid) gives a
    starting value within a few percent even for noisy data; a Levenberg-Marquardt fit of
    ``c + a sin(w t) + b cos(w t)`` to all samples refines it (to rounding error for an exact
    sinusoid).
    """
    centre = 0.5 * (gamma.max() + gamma.min())
    level = 0.25 * (gamma.max() - gamma.min())
    s = gamma - centre
    up = np.flatnonzero((s[:-1] < level) & (s[1:] >= level))
    down = np.flatnonzero((s[:-1] > -level) & (s[1:] <= -level))
    events = sorted([(i, level) for i in up] + [(i, -level) for i in down])
    times = []
    previous = 0.0
    for i, threshold in events:
        if threshold == previous:
            continue
        previous = threshold
        fraction = (threshold - s[i]) / (s[i + 1] - s[i])
        times.append(t[i] + fraction * (t[i + 1] - t[i]))
    if len(times) < 2:
        raise ValueError(
            "time spans less than one full period of the strain oscillation (fewer than two "
            "half-period crossings found); at least one full period is required"
        )
    half_period = np.polyfit(np.arange(len(times)), times, 1)[0]
    w0 = np.pi / half_period

    tau = t - 0.5 * (t[0] + t[-1])
    basis = np.stack([np.ones_like(tau), np.sin(w0 * tau), np.cos(w0 * tau)], axis=-1)
    c0, a0, b0 = np.linalg.lstsq(basis, gamma, rcond=None)[0]

    def residuals(p: np.ndarray) -> np.ndarray:
        c, a, b, w = p
        return c + a * np.sin(w * tau) + b * np.cos(w * tau) - gamma

    def jacobian(p: np.ndarray) -> np.ndarray:
        _, a, b, w = p
        sin, cos = np.sin(w * tau), np.cos(w * tau)
        return np.stack([np.ones_like(tau), sin, cos, tau * (a * cos - b * sin)], axis=-1)

    fit = least_squares(
        residuals,
        np.array([c0, a0, b0, w0]),
        jac=jacobian,
        method="lm",
        x_scale="jac",
        xtol=1e-15,
        ftol=1e-15,
        gtol=1e-15,
    )
    return float(abs(fit.x[3]))
