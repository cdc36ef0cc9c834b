"""Neural-network leaf-spring emulator of Kat (2012) ch. 3 section 5, and a rate-independent one.

The thesis network is 2-15-1: inputs displacement and 4-point moving-average velocity, a tanh
hidden layer, a linear output, inputs and output scaled to [-1, 1], trained by
Levenberg-Marquardt. Because velocity is an input its force changes with excitation frequency,
which the real spring does not. The ``"play"`` input set replaces velocity by the outputs of a
few play operators of different widths: they depend only on the sequence of displacement values,
not on time, so the network is rate-independent by construction.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numba
import numpy as np
import numpy.typing as npt
from scipy.optimize import least_squares

from rigdaq.errors import SignalError

FloatArray = npt.NDArray[np.float64]

INPUT_SETS = ("velocity", "play")
#: Default play widths as fractions of the training displacement span.
DEFAULT_PLAY_FRACTIONS = (0.02, 0.06, 0.15)


class ForceModel(Protocol):
    """Anything with a ``force(x)`` history method, e.g. an EPLS model (grey-box data)."""

    def force(self, x: npt.ArrayLike) -> FloatArray:
        """Force history [N] for a displacement history [m]."""
        ...


def _history(x: npt.ArrayLike, name: str = "displacement") -> FloatArray:
    arr = np.ascontiguousarray(x, dtype=np.float64)
    if arr.ndim != 1 or arr.size == 0:
        raise SignalError(f"{name} history must be 1-D and non-empty, got shape {arr.shape}")
    if not np.isfinite(arr).all():
        raise SignalError(f"{name} history contains NaN or Inf")
    return arr


def moving_average_velocity(x: npt.ArrayLike, dt: float, points: int = 4) -> FloatArray:
    """Velocity smoothed by a trailing moving average, Kat (2012) ch. 3 section 5.

    Parameters
    ----------
    x : array_like
        Displacement history [m] at a constant sample interval.
    dt : float
        Sample interval [s].
    points : int
        Length of the moving average (the thesis used 4).

    Returns
    -------
    numpy.ndarray
        Velocity [m/s], same length as ``x``.

    Notes
    -----
    The mean of the last ``points`` backward differences telescopes to
    v[n] = (x[n] - x[n - points]) / (points dt); the first samples average the differences
    that exist, and v[0] = 0.

    Examples
    --------
    >>> moving_average_velocity([0.0, 1.0, 2.0, 3.0, 4.0, 5.0], 0.5).tolist()
    [0.0, 2.0, 2.0, 2.0, 2.0, 2.0]
    """
    xs = _history(x)
    if not (dt > 0.0 and points >= 1):
        raise SignalError(f"need dt > 0 and points >= 1, got dt={dt!r}, points={points!r}")
    index = np.arange(xs.size)
    start = np.maximum(index - points, 0)
    count = (index - start).astype(np.float64)
    count[0] = 1.0  # v[0] = 0: nothing to difference yet
    return (xs - xs[start]) / (count * dt)


@numba.njit(cache=False, nogil=True)
def _play_kernel(x: FloatArray, width: float, initial: float, out: FloatArray) -> None:
    y = initial
    for i in range(x.size):
        xi = x[i]
        if y < xi - width:
            y = xi - width
        elif y > xi + width:
            y = xi + width
        out[i] = y


def play_operator(x: npt.ArrayLike, width: float, initial: float = 0.0) -> FloatArray:
    """Output of a play (backlash) operator of half-width ``width`` for a displacement history.

    Parameters
    ----------
    x : array_like
        Displacement history [m].
    width : float
        Half-width r >= 0 of the play [m].
    initial : float
        Output before the first sample (0: a virgin spring at rest at x = 0).

    Returns
    -------
    numpy.ndarray
        y[n] = min(max(y[n-1], x[n] - r), x[n] + r).

    Notes
    -----
    The update is exact for any path that is monotone between samples, so the output at a
    sample depends only on the displacement values, never on the time between them: the
    operator is rate-independent by construction (Visintin's definition of hysteresis).

    Examples
    --------
    >>> play_operator([0.0, 2.0, 1.0, -1.0], 0.5).tolist()
    [0.0, 1.5, 1.5, -0.5]
    """
    xs = _history(x)
    if not (np.isfinite(width) and width >= 0.0):
        raise SignalError(f"play width must be finite and >= 0, got {width!r}")
    out = np.empty_like(xs)
    _play_kernel(xs, float(width), float(initial), out)
    return out


@dataclass(frozen=True)
class Network:
    """A one-hidden-layer tanh network with linear output and min-max scaling of both ends.

    ``inputs -> u = (inputs - in_offset) * in_gain`` (each column to [-1, 1]),
    ``y = w_out . tanh(w_hidden u + b_hidden) + b_out``, ``output = y / out_gain + out_offset``.
    """

    w_hidden: FloatArray
    b_hidden: FloatArray
    w_out: FloatArray
    b_out: float
    in_offset: FloatArray
    in_gain: FloatArray
    out_offset: float
    out_gain: float

    @property
    def shape(self) -> tuple[int, int, int]:
        """(inputs, hidden, outputs), e.g. (2, 15, 1)."""
        hidden, inputs = self.w_hidden.shape
        return inputs, hidden, 1

    def __call__(self, inputs: npt.ArrayLike) -> FloatArray:
        """Network output for inputs of shape (N, n_inputs)."""
        u = (np.asarray(inputs, dtype=np.float64) - self.in_offset) * self.in_gain
        hidden = np.tanh(u @ self.w_hidden.T + self.b_hidden)
        return (hidden @ self.w_out + self.b_out) / self.out_gain + self.out_offset


def _minmax(values: FloatArray) -> tuple[FloatArray, FloatArray]:
    low, high = values.min(axis=0), values.max(axis=0)
    span = np.where(high > low, high - low, 1.0)
    return (high + low) / 2.0, 2.0 / span


def _nguyen_widrow(inputs: int, hidden: int, seed: int) -> FloatArray:
    # MATLAB's default initialisation for tansig layers (Nguyen & Widrow 1990).
    rng = np.random.default_rng(seed)
    beta = 0.7 * hidden ** (1.0 / inputs)
    weights = rng.uniform(-1.0, 1.0, (hidden, inputs))
    weights *= beta / np.linalg.norm(weights, axis=1, keepdims=True)
    biases = rng.uniform(-beta, beta, hidden)
    output = rng.uniform(-0.5, 0.5, hidden)
    return np.concatenate([weights.ravel(), biases, output, [0.0]])


def _unpack(theta: FloatArray, inputs: int, hidden: int) -> tuple[FloatArray, ...]:
    split = hidden * inputs
    w1 = theta[:split].reshape(hidden, inputs)
    return w1, theta[split : split + hidden], theta[split + hidden : split + 2 * hidden], theta[-1:]


def _training_data(
    inputs: npt.ArrayLike, target: npt.ArrayLike, hidden: int
) -> tuple[FloatArray, FloatArray]:
    """Inputs (N, n) and target (N,) as float arrays, refused (SignalError) where they hold NaN
    or Inf or fewer samples than the network has weights."""
    features = np.asarray(inputs, dtype=np.float64)
    y = np.asarray(target, dtype=np.float64)
    if features.ndim != 2 or y.shape != (features.shape[0],):
        raise SignalError(
            f"inputs (N, n) and target (N,) expected, got {features.shape}, {y.shape}"
        )
    if not (np.isfinite(features).all() and np.isfinite(y).all()):
        raise SignalError("training data contains NaN or Inf")
    weights = hidden * (features.shape[1] + 2) + 1
    if features.shape[0] < weights:
        raise SignalError(f"{features.shape[0]} samples cannot train {weights} weights")
    return features, y


def train_network(
    inputs: npt.ArrayLike,
    target: npt.ArrayLike,
    hidden: int = 15,
    seed: int = 0,
    max_nfev: int = 300,
) -> Network:
    """Fit an n-``hidden``-1 network by Levenberg-Marquardt (scipy ``least_squares``, "lm").

    Parameters
    ----------
    inputs : array_like, shape (N, n_inputs)
        Training inputs; N must be at least the number of weights.
    target : array_like, shape (N,)
        Training output.
    hidden : int
        Hidden tanh neurons (15 in the thesis; below 9 it could not represent the data).
    seed : int
        Seed of the Nguyen-Widrow initialisation: equal seeds give equal networks.
    max_nfev : int
        Cap on residual evaluations of the LM iteration.

    Notes
    -----
    Minimises the sum of squared scaled output errors with the analytic Jacobian
    d y / d w_hidden[h, i] = w_out[h] (1 - a_h^2) u_i, d y / d b_hidden[h] = w_out[h] (1 - a_h^2),
    d y / d w_out[h] = a_h, d y / d b_out = 1, where a = tanh(w_hidden u + b_hidden).
    """
    features, y = _training_data(inputs, target, hidden)
    n_in = features.shape[1]
    in_offset, in_gain = _minmax(features)
    out_offset, out_gain = (float(v[0]) for v in _minmax(y[:, np.newaxis]))
    u = (features - in_offset) * in_gain
    ys = (y - out_offset) * out_gain

    def residual(theta: FloatArray) -> FloatArray:
        w1, b1, w2, b2 = _unpack(theta, n_in, hidden)
        return np.tanh(u @ w1.T + b1) @ w2 + b2[0] - ys

    def jacobian(theta: FloatArray) -> FloatArray:
        w1, b1, w2, _ = _unpack(theta, n_in, hidden)
        a = np.tanh(u @ w1.T + b1)
        da = (1.0 - a * a) * w2
        dw1 = (da[:, :, np.newaxis] * u[:, np.newaxis, :]).reshape(u.shape[0], -1)
        return np.hstack([dw1, da, a, np.ones((u.shape[0], 1))])

    solution = least_squares(
        residual, _nguyen_widrow(n_in, hidden, seed), jac=jacobian, method="lm", max_nfev=max_nfev
    )
    w1, b1, w2, b2 = _unpack(solution.x, n_in, hidden)
    return Network(
        w1.copy(), b1.copy(), w2.copy(), float(b2[0]), in_offset, in_gain, out_offset, out_gain
    )


def _features(
    inputs: str, widths: tuple[float, ...], xs: FloatArray, dt: float | None
) -> FloatArray:
    if inputs == "velocity":
        if dt is None:
            raise SignalError("the velocity-input network needs the sample interval dt")
        return np.column_stack([xs, moving_average_velocity(xs, dt)])
    return np.column_stack([xs] + [play_operator(xs, width) for width in widths])


@dataclass(frozen=True)
class NeuralSpring:
    """A trained leaf-spring emulator: a :class:`Network` and the input set it was trained on.

    ``inputs`` is ``"velocity"`` (the thesis's displacement and 4-point moving-average velocity)
    or ``"play"`` (displacement and play operators of half-widths ``play_widths``).
    """

    network: Network
    inputs: str
    play_widths: tuple[float, ...] = ()

    def features(self, x: npt.ArrayLike, dt: float | None = None) -> FloatArray:
        """Network inputs, shape (N, n_inputs), for a displacement history."""
        return _features(self.inputs, self.play_widths, _history(x), dt)

    def force(self, x: npt.ArrayLike, dt: float | None = None) -> FloatArray:
        """Predicted force history [N]; ``dt`` [s] is needed by the velocity input set only."""
        return self.network(self.features(x, dt))


def train_neural_spring(
    x: npt.ArrayLike,
    force: npt.ArrayLike,
    *,
    inputs: str = "velocity",
    dt: float | None = None,
    hidden: int = 15,
    play_widths: Sequence[float] | None = None,
    seed: int = 0,
    max_nfev: int = 300,
) -> NeuralSpring:
    """Train a leaf-spring emulator on a displacement and force history, Kat (2012) ch. 3 §5.

    Parameters
    ----------
    x, force : array_like
        Training displacement [m] and force [N] histories: the outer loop (a), all loops (b) or
        EPLS-generated data over the working range (c, grey box, see :func:`grey_box_path`).
    inputs : {"velocity", "play"}
        Input set; "velocity" gives the thesis's 2-15-1 network.
    dt : float, optional
        Sample interval [s], required for "velocity".
    hidden, seed, max_nfev : int
        As :func:`train_network`.
    play_widths : sequence of float, optional
        Play half-widths [m] for "play"; default ``DEFAULT_PLAY_FRACTIONS`` of the span of x.
    """
    if inputs not in INPUT_SETS:
        raise SignalError(f"inputs must be one of {INPUT_SETS}, got {inputs!r}")
    xs = _history(x)
    target = _history(force, "force")
    if target.shape != xs.shape:
        raise SignalError(f"displacement {xs.shape} and force {target.shape} lengths differ")
    widths: tuple[float, ...] = ()
    if inputs == "play":
        if play_widths is None:
            widths = tuple(fraction * float(np.ptp(xs)) for fraction in DEFAULT_PLAY_FRACTIONS)
        else:
            widths = tuple(float(width) for width in play_widths)
        if not widths:
            raise SignalError("the play input set needs at least one play width")
    features = _features(inputs, widths, xs, dt)
    network = train_network(features, target, hidden, seed, max_nfev)
    return NeuralSpring(network, inputs, widths)


def grey_box_path(
    x_min: float,
    x_max: float,
    reversals: int,
    sample_rate: float,
    frequency: float = 0.25,
    seed: int = 0,
) -> tuple[FloatArray, FloatArray]:
    """A random displacement path over a working range, to generate grey-box training data.

    Parameters
    ----------
    x_min, x_max : float
        Working range [m].
    reversals : int
        Number of random turning points, uniform in the range (large and small cycles alike).
    sample_rate : float
        Samples per second.
    frequency : float
        Each branch is a half cosine lasting 1 / (2 frequency), as a sine of that frequency.
    seed : int
        Seed of the turning points.

    Returns
    -------
    (t, x) : tuple of numpy.ndarray
        Time [s] and displacement [m]; feed x to an EPLS ``force`` for the target (Kat (2012)
        recommends EPLS data over the whole range, ch. 3 §5).
    """
    if not (x_max > x_min and reversals >= 1 and sample_rate > 0 and frequency > 0):
        raise SignalError("grey_box_path needs x_max > x_min, reversals >= 1, positive rates")
    rng = np.random.default_rng(seed)
    points = np.concatenate([[0.0], rng.uniform(x_min, x_max, reversals)])
    per_branch = max(2, round(sample_rate / (2.0 * frequency)))
    s = np.arange(per_branch) / per_branch
    shape = (1.0 - np.cos(np.pi * s)) / 2.0
    x = (points[:-1, None] + (points[1:] - points[:-1])[:, None] * shape).ravel()
    x = np.append(x, points[-1])
    return np.arange(x.size) / sample_rate, x


def frequency_spread(
    spring: NeuralSpring | ForceModel,
    amplitude: float,
    offset: float,
    frequencies: Sequence[float],
    sample_rate: float,
    phases: int = 100,
) -> float:
    """Largest force difference [N] across frequencies for one sine, at common phases.

    Each frequency drives ``offset + amplitude sin(2 pi f t)`` for two cycles at ``sample_rate``;
    the second cycle's force is interpolated to the phases k / ``phases`` and the spread
    (max - min over frequencies) is maximised over phase. When every ``sample_rate / (f
    phases)`` is a whole number (and a multiple of 4 / ``phases``, so the peaks are sampled),
    every frequency samples those phases exactly and a rate-independent model scores ~0;
    otherwise the phase interpolation adds its own small error.
    """
    grid = np.arange(phases) / phases
    curves = []
    for frequency in frequencies:
        t = np.arange(round(2.0 * sample_rate / frequency) + 1) / sample_rate
        x = offset + amplitude * np.sin(2.0 * np.pi * frequency * t)
        dt = 1.0 / sample_rate
        f = spring.force(x, dt) if isinstance(spring, NeuralSpring) else spring.force(x)
        first = max(int(np.searchsorted(t * frequency, 1.0)) - 1, 0)  # bracket phase 0 too
        curves.append(np.interp(grid, t[first:] * frequency - 1.0, f[first:]))
    stack = np.array(curves)
    return float(np.max(stack.max(axis=0) - stack.min(axis=0)))
