"""One colour per target shape index ``p0``, shared by ``rheoframe figures`` and
``rheoframe paper``.

The paper's values ``p0 = 3.50, 3.55, ..., 4.10`` get the paper's colours
(:data:`PAPER_COLOURS`); every other ``p0`` gets a colour of one continuous map through them
(:func:`p0_colour`), so that, for example, ``p0 = 3.62`` lies between the green of 3.60 and
the blue of 3.65 and is neither.  The module needs numpy only (no matplotlib).
"""

from __future__ import annotations

import numpy as np

__all__ = ["PAPER_P0", "PAPER_COLOURS", "p0_colour", "FADE_BELOW", "FADE_ABOVE", "FADE_SCALE"]

#: The paper's target shape indices, dimensionless: 3.50, 3.55, ..., 4.10 (Figs. 2 and 3:
#: 3.50 to 4.00; Fig. 1a: 3.80 to 4.10).
PAPER_P0 = tuple(round(3.50 + 0.05 * k, 2) for k in range(13))

#: The paper's colour coding, one colour per ``p0`` of :data:`PAPER_P0` (Fig. 2 caption:
#: "black, red, green ... orange curves downwards; curve for p0* = 3.85 in purple"; the
#: order is xmgrace's default palette).  Grace's pure yellow, light grey and light green are
#: darkened to stay legible on white; 4.05 and 4.10 (Fig. 1a) continue the palette.
PAPER_COLOURS = ("#000000", "#e41a1c", "#1a9e1a", "#1f3fd6", "#9c8600", "#a0522d", "#7f7f7f",
                 "#8b00c9", "#00a8b5", "#e600e6", "#ff8c00", "#4b0082", "#800040")

#: Colours that ``p0`` below 3.50 and above 4.10 fade towards, from black and from maroon
#: (far from every paper colour on the way).
FADE_BELOW, FADE_ABOVE = "#5f9ea0", "#ff99cc"
#: Shape-index scale of that fade, dimensionless: the blend is ``tanh(distance / scale)``.
FADE_SCALE = 0.3



def _rgb(colour: str) -> np.ndarray:
    """``"#rrggbb"`` -> its red, green and blue, 0 to 255."""
    return np.array([int(colour[i:i + 2], 16) for i in (1, 3, 5)], dtype=float)


_NODES = np.array(PAPER_P0)
_RGB = np.array([_rgb(c) for c in PAPER_COLOURS])


def p0_colour(p0: float) -> str:
    """Return the colour of the curves of one target shape index.

    The paper's colour at each of its values (:data:`PAPER_P0`), and in between a linear
    blend of the two neighbouring paper colours (in sRGB), so the map is continuous and
    ``p0 = 3.60`` and ``3.62`` differ.  Below 3.50 the colour fades from black towards
    :data:`FADE_BELOW`, above 4.10 from maroon towards :data:`FADE_ABOVE`, by
    ``tanh(distance / FADE_SCALE)``.

    Parameters
    ----------
    p0 : float
        Target shape index, dimensionless; any finite value.

    Returns
    -------
    str
        Hex colour ``"#rrggbb"`` (3.50 black, 3.55 red, 3.60 green, ..., 3.85 = p0*
        purple, ..., 4.00 orange).

    Raises
    ------
    ValueError
        If ``p0`` is not finite.
    """
    value = float(p0)
    if not np.isfinite(value):
        raise ValueError(f"p0 = {p0!r} has no colour: p0 must be finite")
    nearest = int(np.argmin(np.abs(_NODES - value)))
    if abs(_NODES[nearest] - value) < 1e-9:                       # the paper's own values
        return PAPER_COLOURS[nearest]
    if value < _NODES[0]:
        weight = np.tanh((_NODES[0] - value) / FADE_SCALE)
        rgb = (1 - weight) * _RGB[0] + weight * _rgb(FADE_BELOW)
    elif value > _NODES[-1]:
        weight = np.tanh((value - _NODES[-1]) / FADE_SCALE)
        rgb = (1 - weight) * _RGB[-1] + weight * _rgb(FADE_ABOVE)
    else:
        rgb = np.array([np.interp(value, _NODES, _RGB[:, i]) for i in range(3)])
    return "#" + "".join(f"{int(round(c)):02x}" for c in rgb)
