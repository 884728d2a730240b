"""Standard normal draws for the particle filter: the ziggurat method (Marsaglia and Tsang
2000, "The ziggurat method for generating random variables", J. Stat. Softw. 5(8)) compiled,
on the raw words of the filter's own ``np.random.Generator`` (``bit_generator.random_raw``).

Why not ``rng.standard_normal``: at the filter's size (20 vehicles x 64 particles per step) it
costs about twice what ``random_raw`` plus this kernel cost (numpy draws each normal through a
call per element, and a 64-bit word each); the filter's normals were its largest single cost.
Each 64-bit word gives two draws of 32 bits, as numpy's float32 normals do: 8 bits pick the
layer, one the sign and 23 the position in the layer, so a draw is N(0, 1) up to the tables'
rounding and a resolution of 2^-23 of its layer's width (below 5e-7; the filter's random walk
scales it by its step deviation), which no statistic of the filter resolves. The sequence
differs from ``standard_normal``'s: seeded runs are reproducible, not equal to runs that drew
with ``standard_normal``.

Layers: ``f(x) = exp(-x^2 / 2)``, 256 layers of area ``v`` each: layer 0 is the rectangle
``[0, r] x [0, f(r)]`` with the tail beyond ``r`` (its virtual width ``x_0 = v / f(r)``); layer
``i >= 1`` the rectangle ``[0, x_i] x [f(x_i), f(x_{i+1})]``, ``x_1 = r``,
``x_{i+1} = f^-1(f(x_i) + v / x_i)``, ``x_256 = 0``. ``x = U x_i`` is accepted when below
``x_{i+1}`` (about 99 % of draws); else the tail (layer 0: Marsaglia's exponential rejection,
two more 32-bit uniforms per try) or the wedge (one more: a uniform height, accepted under
``f``), or a fresh draw.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
HalfArray = NDArray[np.uint32]

LAYERS = 256
TAIL_START = 3.6541528853610088
"""``r``: where the tail starts (the 256-layer value of Marsaglia and Tsang)."""
LAYER_AREA = 0.00492867323399
"""``v``: the area of each layer under the unnormalised density ``exp(-x^2 / 2)``."""
POSITION_BITS = 23
"""Bits of a draw's position in its layer (8 pick the layer, 1 the sign)."""
_TO_POSITION = 2.0**-POSITION_BITS
_TO_UNIT = 2.0**-32


def _tables() -> FloatArray:
    """(3, 257): the layer edges ``x_i``, the acceptance thresholds ``floor(2^23 x_{i+1} /
    x_i)`` (integers, exact in float64; the last entry unused) and the densities ``f(x_i)``."""
    r, v = TAIL_START, LAYER_AREA
    x = np.empty(LAYERS + 1)
    x[0] = v / math.exp(-0.5 * r * r)
    x[1] = r
    for i in range(1, LAYERS - 1):
        x[i + 1] = math.sqrt(-2.0 * math.log(math.exp(-0.5 * x[i] ** 2) + v / x[i]))
    x[LAYERS] = 0.0
    accept = np.zeros(LAYERS + 1)
    for i in range(LAYERS):
        accept[i] = math.floor(2.0**POSITION_BITS * x[i + 1] / x[i])
    return np.stack([x, accept, np.exp(-0.5 * x * x)])


TABLES = _tables()
EDGES = TABLES[0]


@njit(cache=True, error_model="numpy")
def tail_draw(half: HalfArray, p: int, r: float) -> tuple[float, int]:  # pragma: no cover
    """A normal conditioned on exceeding ``r`` from the 32-bit words ``half[p:]`` (Marsaglia's
    exponential rejection: ``t = -log(u1) / r`` kept when ``-2 log(u2) > t^2``; two words per
    try, uniforms in (0, 1]) and the next word's index; the index is -1 when the words ran
    out."""
    n_half = half.shape[0]
    while p + 2 <= n_half:
        u1 = (float(half[p]) + 1.0) * _TO_UNIT
        u2 = (float(half[p + 1]) + 1.0) * _TO_UNIT
        p += 2
        t = -math.log(u1) / r
        if -2.0 * math.log(u2) > t * t:
            return r + t, p
    return 0.0, -1


@njit(cache=True, error_model="numpy")
def ziggurat_fill(half: HalfArray, out: FloatArray, filled: int,
                  tables: FloatArray) -> int:  # pragma: no cover - compiled
    """Fill ``out[filled:]`` with standard normals from the 32-bit words ``half``, in order;
    returns how many entries of ``out`` are filled when done or when the words run out (a draw
    that ran out of words is discarded whole, so the caller continues with fresh words)."""
    edges, accept, density = tables[0], tables[1], tables[2]
    size = out.shape[0]
    n_half = half.shape[0]
    p = 0
    while filled < size:
        if p >= n_half:
            return filled
        v = np.int64(half[p])
        p += 1
        layer = v & 0xFF
        # the sign as a factor, not a branch: it is a coin flip, which a branch mispredicts
        # half the time (that cost more than the rest of the fast path)
        sign = 1.0 - 2.0 * float((v >> 8) & 1)
        position = float(v >> 9)
        x = position * _TO_POSITION * edges[layer]
        if position < accept[layer]:  # inside the layer's inner rectangle: the fast path
            out[filled] = x * sign
            filled += 1
            continue
        if layer == 0:  # the tail beyond r
            x, p = tail_draw(half, p, edges[1])
            if p < 0:
                return filled
            out[filled] = x * sign
            filled += 1
            continue
        if p >= n_half:  # the wedge: a uniform height between the layer's bottom and top
            return filled
        height = float(half[p]) * _TO_UNIT
        p += 1
        y = density[layer] + height * (density[layer + 1] - density[layer])
        if y < math.exp(-0.5 * x * x):
            out[filled] = x * sign
            filled += 1
        # else: rejected, a fresh draw for the same entry
    return filled


def _bits(rng: np.random.Generator) -> np.random.BitGenerator:
    """``rng``'s bit generator (a seam for the tests' short chunks)."""
    return rng.bit_generator


def fill_normals(rng: np.random.Generator, out: FloatArray) -> FloatArray:
    """:func:`standard_normal_into` without the check of ``out`` (the filter's own buffer)."""
    filled, size = 0, out.shape[0]
    bits = _bits(rng)
    while filled < size:
        missing = size - filled
        # a few % of draws take more words (wedge tests, tail tries, fresh starts): with this
        # margin about 1 % of fills of 20 x 64 need a second chunk (measured), which costs
        # less on average than a wider margin; each 64-bit word is two 32-bit ones
        half = bits.random_raw((missing + missing // 64 + 24 + 1) // 2).view(np.uint32)
        filled = ziggurat_fill(half, out, filled, TABLES)
    return out


def standard_normal_into(rng: np.random.Generator, out: FloatArray) -> FloatArray:
    """Fill the 1-d C-contiguous float64 array ``out`` with standard normals from ``rng``'s
    bit generator (words drawn in chunks of the entries still missing plus a margin for the
    draws that take more than one word; what a chunk leaves unused is dropped, so the
    generator's stream depends only on the seed and the sizes asked for). Returns ``out``."""
    if out.ndim != 1 or out.dtype != np.float64 or not out.flags.c_contiguous:
        raise ValueError(f"out must be a 1-d C-contiguous float64 array, got a {out.ndim}-d "
                         f"{out.dtype} array")
    return fill_normals(rng, out)
