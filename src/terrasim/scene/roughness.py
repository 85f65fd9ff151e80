"""Random rough surfaces on a terrain grid, by spectral synthesis: white noise, Fourier-transformed (numpy.fft),
shaped by the square root of a spectrum and transformed back. x runs along the terrain (rows' last axis), y across.

Two families (``[terrain.roughness] kind``):

* ``gaussian``, ``exponential``: a stationary, isotropic Gaussian random field of RMS height sigma and correlation
  length l, the lag at which its autocorrelation falls to 1/e, with the covariance

      (R1) C(r) = sigma^2 exp(-(r / l)^2)     gaussian;    spectrum S(k) = sigma^2 l^2 / (4 pi) exp(-k^2 l^2 / 4)
      (R2) C(r) = sigma^2 exp(-r / l)         exponential; spectrum S(k) = sigma^2 l^2 / (2 pi) (1 + k^2 l^2)^(-3/2)

  (S(k): the 2-D power spectral density, per (rad/m)^2, of k = |(k_x, k_y)|). The spectrum synthesised is S folded
  into the grid's band (its aliases summed): the discrete Fourier transform of C sampled at the grid's lags on a
  periodic grid padded by ``PADDING`` l along each axis (circulant embedding; Dietrich & Newsam 1997, SIAM J.
  Sci. Comput. 18(4)), so the field's covariance at the terrain's lags is C's, to within C(4 l) (e^-16, e^-4) where
  4 l is less than the terrain's size (the padding is at most the terrain's own size).

* ``iso8608``: ISO 8608's road profile, the one-sided displacement PSD of the height along x

      (R3) G_d(n) = G_d(n0) (n / n0)^-w,   n0 = 0.1 cycles/m, w = 2

  with G_d(n0) of the road class (``ISO8608_CLASSES``), from n_low = 1 / (the terrain's length), the longest wave it
  holds, to n_high = 1 / (2 cells), the grid's Nyquist frequency, and nothing outside; so each row's variance is

      (R4) sigma^2 = integral of G_d from n_low to n_high = G_d(n0) n0^2 (1 / n_low - 1 / n_high)     (w = 2)

  Across the terrain, each n_x's variance is spread over n_y as an isotropic surface with that profile spreads it,

      (R5) S(n_x, n_y) proportional to (n_x^2 + n_y^2)^(-(w + 1) / 2)

  normalised per n_x, so a profile along x has exactly (R3): long waves run straight across a narrow terrain, short
  ones vary across it. Each frequency bin carries the integral of (R3) over it (not its centre value: n^-2 varies
  fast near n_low). Generated on a grid of twice the terrain's size along each axis (not periodic over the terrain).
  ISO 8608 classifies roads over 0.011 to 2.83 cycles/m; a terrain of metres on millimetre cells carries the power
  law to wavelengths of centimetres, far beyond that range: a model's extrapolation, not the standard's data.

Every field is one draw of a ``numpy.random.Generator``: the same generator state gives the same field.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.fft

from terrasim.errors import InputError
from terrasim.kernels.memory import check_fits

# ISO 8608 road classes: G_d(n0) [m^3] at n0 = 0.1 cycles/m, the geometric mean of each class's range (A: below
# 32e-6, B: 32e-6 to 128e-6, ..., H: above 131072e-6; each class four times the last). ISO 8608:1995 and :2016,
# "Mechanical vibration -- Road surface profiles -- Reporting of measured data", the road classification by degree
# of unevenness.
ISO8608_CLASSES = {"A": 16e-6, "B": 64e-6, "C": 256e-6, "D": 1024e-6, "E": 4096e-6, "F": 16384e-6, "G": 65536e-6,
                   "H": 262144e-6}
ISO8608_N0 = 0.1  # cycles/m, the reference spatial frequency
ISO8608_WAVINESS = 2.0  # w
PADDING = 4.0  # correlation lengths of padding along each axis (gaussian, exponential)
MIN_CORRELATION_CELLS = 2.0  # a correlation length of fewer cells is not resolved by the grid
BYTES_PER_CELL = 6 * 8  # per cell of the padded grid: noise, lags, covariance, its transform, the field (float64)

COVARIANCES = {
    "gaussian": lambda r: np.exp(-(r * r)),  # eq. R1, of r / l
    "exponential": lambda r: np.exp(-r),  # eq. R2, of r / l
}
KEYS = {"gaussian": ("rms", "correlation_length"), "exponential": ("rms", "correlation_length"),
        "iso8608": ("road_class",)}
MEANINGS = {"rms": "the RMS height [m]", "correlation_length": "the correlation length [m]",
            "road_class": "an ISO 8608 road class, A to H"}


def check_roughness(spec, *, cell_size: float, length: float, field: str = "terrain.roughness") -> None:
    """The keys ``spec.kind`` takes, and a correlation length the grid resolves and the terrain holds: from
    ``MIN_CORRELATION_CELLS`` cells to the terrain's length. An ``InputError`` naming the key otherwise."""
    for name in ("rms", "correlation_length", "road_class"):
        value = getattr(spec, name)
        if name in KEYS[spec.kind] and value is None:
            raise InputError(f"{field}.{name}", "<missing>", f"a value for kind = {spec.kind!r}: {MEANINGS[name]}")
        if name not in KEYS[spec.kind] and value is not None:
            owners = " and ".join(repr(kind) for kind, keys in KEYS.items() if name in keys)
            raise InputError(f"{field}.{name}", value, f"unset for kind = {spec.kind!r} (a key of kind {owners})")
    if spec.correlation_length is not None:
        check_correlation_length(f"{field}.correlation_length", spec.correlation_length, cell_size, length)


def check_correlation_length(field: str, value: float, cell_size: float, length: float) -> None:
    low = MIN_CORRELATION_CELLS * cell_size
    if not low <= value <= length:
        raise InputError(field, value, f"[{low:g}, {length:g}] m: from {MIN_CORRELATION_CELLS:g} cells "
                         f"({cell_size:g} m each) to the terrain's length")


def check_roughness_under_wheel(spec, *, cell_size: float, length: float, radius: float,
                                field: str = "terrain.roughness") -> None:
    """An RMS height (given, or an ISO class's over this terrain, eq. R4) of at most the wheel radius ``radius``."""
    if spec.kind == "iso8608":
        rms = iso8608_rms(spec.road_class, cell_size=cell_size, length=length)
        if rms > radius:
            raise InputError(f"{field}.road_class", spec.road_class, f"a class whose RMS height over this terrain is "
                             f"at most the wheel radius {radius:g} m (class {spec.road_class}: {rms:.3g} m)")
    elif spec.rms > radius:
        raise InputError(f"{field}.rms", spec.rms, f"[0, {radius:g}] m: at most the smaller wheel's radius")


def iso8608_band(cell_size: float, length: float) -> tuple[float, float]:
    """(n_low, n_high) [cycles/m]: the longest wave the terrain holds, the grid's Nyquist frequency."""
    return 1.0 / length, 0.5 / cell_size


def iso8608_psd(road_class: str, n) -> np.ndarray:
    """G_d(n) [m^3], the class's one-sided displacement PSD at spatial frequencies n [cycles/m] (eq. R3)."""
    n = np.asarray(n, dtype=float)
    return ISO8608_CLASSES[road_class] * (n / ISO8608_N0) ** -ISO8608_WAVINESS


def iso8608_rms(road_class: str, *, cell_size: float, length: float) -> float:
    """The RMS height [m] of the class's profile over the band the terrain's grid holds (eq. R4)."""
    low, high = iso8608_band(cell_size, length)
    return math.sqrt(_iso8608_integral(road_class, low, high))


def _iso8608_integral(road_class: str, low, high):
    """The integral of G_d over [low, high] (eq. R4, over a band or a bin; w = 2 there, any w != 1 here)."""
    w = ISO8608_WAVINESS
    return ISO8608_CLASSES[road_class] * ISO8608_N0 ** w * (low ** (1.0 - w) - high ** (1.0 - w)) / (w - 1.0)


def rough_surface(spec, shape: tuple[int, int], cell_size: float, rng: np.random.Generator) -> np.ndarray:
    """A (ny, nx) height field [m] of the roughness ``spec`` (``[terrain.roughness]``) on cells of ``cell_size``."""
    if spec.kind == "iso8608":
        return iso8608_field(spec.road_class, shape, cell_size, rng)
    return gaussian_field(spec.rms, spec.correlation_length, shape, cell_size, rng, covariance=spec.kind)


def gaussian_field(rms: float, correlation_length: float, shape: tuple[int, int], cell_size: float,
                   rng: np.random.Generator, *, covariance: str = "gaussian") -> np.ndarray:
    """A (ny, nx) Gaussian random field of RMS ``rms`` and covariance ``covariance`` (eq. R1 or R2) of correlation
    length ``correlation_length`` [m], by circulant embedding on a padded periodic grid."""
    cells = [min(n, math.ceil(PADDING * correlation_length / cell_size)) + n for n in shape]
    my, mx = (_even_fast_length(n) for n in cells)
    _check_memory(my * mx, cell_size)
    lag_y, lag_x = (np.minimum(np.arange(m), m - np.arange(m)) * (cell_size / correlation_length) for m in (my, mx))
    correlation = COVARIANCES[covariance](np.hypot(lag_y[:, None], lag_x[None, :]))
    # the circulant covariance's eigenvalues: real (the lags are symmetric); negative ones (a covariance too long for
    # the padded grid) are dropped and the rest scaled to keep the variance
    eigen = np.clip(np.fft.rfft2(correlation).real, 0.0, None)
    del correlation
    total = 2.0 * eigen.sum() - eigen[:, 0].sum() - eigen[:, -1].sum()  # over the full plane: +-k_x but 0, Nyquist
    amplitude = np.sqrt(eigen * (rms * rms * my * mx / total))
    return _shaped_noise(amplitude, (my, mx), rng)[: shape[0], : shape[1]]


def iso8608_field(road_class: str, shape: tuple[int, int], cell_size: float, rng: np.random.Generator) -> np.ndarray:
    """A (ny, nx) height field [m] whose profile along x has ISO 8608's PSD of ``road_class`` (eq. R3) from one wave
    over the terrain's length to the grid's Nyquist frequency, spread across y as an isotropic surface (eq. R5)."""
    ny, nx = shape
    my, mx = (_even_fast_length(2 * n) for n in shape)
    _check_memory(my * mx, cell_size)
    low, high = iso8608_band(cell_size, nx * cell_size)
    frequency_x = np.fft.rfftfreq(mx, cell_size)
    frequency_y = np.fft.fftfreq(my, cell_size)
    step = frequency_x[1]
    bin_low = np.clip(frequency_x - 0.5 * step, low, high)
    bin_high = np.clip(frequency_x + 0.5 * step, low, high)
    inside = bin_high > bin_low
    variance = np.zeros_like(frequency_x)  # each n_x bin's share of eq. R4 (one-sided)
    variance[inside] = _iso8608_integral(road_class, bin_low[inside], bin_high[inside])
    # two-sided: a bin's variance is split between +n_x and -n_x, except at the Nyquist frequency (one coefficient;
    # the grid is even); n_x = 0 carries none (low > 0)
    variance[:-1] *= 0.5
    spread = np.zeros((my, frequency_x.size))
    columns = np.flatnonzero(inside)
    # eq. R5, normalised per column
    weight = (frequency_x[None, columns] ** 2 + frequency_y[:, None] ** 2) ** (-(ISO8608_WAVINESS + 1.0) / 2.0)
    spread[:, columns] = weight / weight.sum(axis=0)
    amplitude = np.sqrt(spread * variance[None, :] * (my * mx))
    return _shaped_noise(amplitude, (my, mx), rng)[:ny, :nx]


def _even_fast_length(n: int) -> int:
    """The least even length >= n whose FFT is fast (5-smooth): even, so the real FFT's last column is Nyquist's."""
    return 2 * scipy.fft.next_fast_len(-(-n // 2), real=True)


def _shaped_noise(amplitude: np.ndarray, shape: tuple[int, int], rng: np.random.Generator) -> np.ndarray:
    """White noise of unit variance on ``shape``, its real FFT multiplied by ``amplitude`` (sqrt(N P_k), P_k the
    variance of wave k, two-sided), transformed back: a real field of variance sum(P_k)."""
    noise = rng.standard_normal(shape)
    return np.fft.irfft2(np.fft.rfft2(noise) * amplitude, s=shape)


def _check_memory(padded_cells: int, cell_size: float) -> None:
    check_fits("terrain.cell_size", cell_size, padded_cells * BYTES_PER_CELL,
               f"the random terrain's padded grid ({padded_cells} cells)")
