"""Feedforward backprop networks: the paper's neural controller (section 4.2; docs/paper.md).

`BPNet` maps image features (pixels, degrees) to joint angles (degrees). scikit-learn
style: `__init__` only stores hyperparameters, `fit(X, Y)` returns self, learned state ends
in `_`. Inputs are standardised and targets scaled inside `fit` (the scalers are fitted on
the training data and saved with the model), so callers pass pixels and degrees.

Two optimizers:

- ``"delta"``: the generalised delta rule with momentum (Rumelhart, Hinton & Williams 1986;
  written out in `_DeltaRule`), ``v <- momentum v - learning_rate dE/dw``, ``w <- w + v``;
  full batch (vectorised, one update per epoch), ``"online"`` (one update per sample,
  shuffled each epoch) or mini batches of an integer size.
- ``"lm"``: Levenberg-Marquardt, a damped Gauss-Newton step ``(J'J + mu I) h = -J'r`` on the
  exact Jacobian of the residuals (computed analytically), with Nielsen's damping update.
  For small data sets it reaches far lower error than gradient descent; ``epochs`` is then
  the maximum number of LM iterations. It only takes steps that lower the objective and
  keep |w| <= max_weight, so it cannot diverge. Cost per iteration ~ N K P^2 (N samples,
  K outputs, P parameters): 3x10x10x4 on 300 samples ~4 ms, (4, 16, 16, 4) ~18 ms. With
  few samples (N K < P) it interpolates; a small ``alpha`` (1e-3) generalises better.

The objective, in scaled units, is ``E = 1/(2N) sum_n sum_k e_nk^2 + alpha/(2N) |W|^2``
(weights only, not biases), ``e = net(x) - y``. ``loss_curve_`` records the mean squared
error ``mean(e^2)`` over samples and outputs (scaled units) per epoch, before that epoch's
update.

Weights are kept in one flat vector; layer ``l`` is a view of shape ``(n_in + 1, n_out)``
whose last row is the bias, so ``z = [a, 1] @ W``.
"""

from __future__ import annotations

import contextlib
import functools
import math
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from empirobot.errors import EmpirobotError, NotFittedError

MODEL_KIND = "bpnet"
MODEL_VERSION = 1
ACTIVATIONS = ("sigmoid", "tanh", "relu", "linear")
OUTPUTS = ("linear", "sigmoid")
OPTIMIZERS = ("delta", "lm")
DEFAULT_EPOCHS = {"delta": 20000, "lm": 100}
_SIGMOID_LO, _SIGMOID_HI = 0.1, 0.9  # sigmoid outputs: targets scaled into [0.1, 0.9]

Callback = Callable[[int, float], bool | None]


class TrainingDivergedError(EmpirobotError):
    """Training produced a NaN/inf loss or exploding weights; the net kept its last good
    weights."""


# --------------------------------------------------------------------------- activations
# Each unit computes a = f(z). The delta rule needs f'(z); for these four it is a function of
# the activation a itself, so the backward pass never keeps z: one helper per activation.


def _sigmoid_prime(a: np.ndarray, out: np.ndarray) -> np.ndarray:
    """Logistic f(z) = 1 / (1 + exp(-z)): f' = a (1 - a)."""
    np.subtract(1.0, a, out=out)
    return np.multiply(out, a, out=out)


def _tanh_prime(a: np.ndarray, out: np.ndarray) -> np.ndarray:
    """tanh: f' = 1 - a^2."""
    np.multiply(a, a, out=out)
    return np.subtract(1.0, out, out=out)


def _relu_prime(a: np.ndarray, out: np.ndarray) -> np.ndarray:
    """max(z, 0): f' = step(z) = sign(a), since a >= 0."""
    return np.sign(a, out=out)


def _linear_prime(a: np.ndarray, out: np.ndarray) -> np.ndarray:
    """Identity: f' = 1."""
    out.fill(1.0)
    return out


def _relu(z: np.ndarray, out: np.ndarray) -> np.ndarray:
    return np.maximum(z, 0.0, out=out)


def _identity(z: np.ndarray, out: np.ndarray) -> np.ndarray:
    if out is not z:
        out[...] = z
    return out


@dataclass(frozen=True)
class _Activation:
    """f(z, out=...) writes a = f(z) (in place when out is z); prime(a, out) writes f'(z)."""

    f: Callable[..., np.ndarray]
    prime: Callable[[np.ndarray, np.ndarray], np.ndarray]
    linear: bool = False


def _activation(name: str) -> _Activation:
    """The activation called `name` (one of ACTIVATIONS)."""
    if name == "sigmoid":
        from scipy.special import expit  # one ufunc call, no overflow for large |z|

        return _Activation(expit, _sigmoid_prime)
    if name == "tanh":
        return _Activation(np.tanh, _tanh_prime)
    if name == "relu":
        return _Activation(_relu, _relu_prime)
    return _Activation(_identity, _linear_prime, linear=True)


@functools.cache
def _blas_controller() -> Any:
    """threadpoolctl's controller, made once (it inspects the loaded libraries)."""
    import scipy.linalg  # noqa: F401  (load scipy's own BLAS before the controller looks)
    from threadpoolctl import ThreadpoolController

    return ThreadpoolController()


def _one_blas_thread() -> contextlib.AbstractContextManager[Any]:
    """Limit BLAS to one thread while training, when threadpoolctl is installed.

    The nets' matrices are small (~200 x 200): a second BLAS thread gains ~20 % on an idle
    machine but costs up to 7x when the cores are busy (OpenBLAS threads spin), and one
    thread makes results independent of the machine's thread count.
    """
    try:
        import threadpoolctl  # noqa: F401
    except ImportError:
        return contextlib.nullcontext()
    return _blas_controller().limit(limits=1, user_api="blas")


# --------------------------------------------------------------------------- the delta rule


class _Slot:
    """Rows (theta, velocity, gradient) of the delta rule's state, (3, n_params), with views
    of theta and of the gradient per layer."""

    def __init__(self, net: BPNet) -> None:
        self.rows = np.zeros((3, net.n_params_))
        self.theta = self.rows[0]
        weights = net._views(self.theta)
        self.W_T = [w.T for w in weights]  # (n_out, n_in + 1): z = W' [a; 1]
        self.W_in = [w[:-1] for w in weights]  # (n_in, n_out): the bias row dropped
        self.grad = net._views(self.rows[2])  # dE/dW per layer, (n_in + 1, n_out)


class _Batch:
    """Buffers for batches of m samples. Activations are stored transposed, one column per
    sample, with a last row of ones for the bias: a_ones[l] is [a_l; 1], (units + 1, m)."""

    def __init__(self, layers: tuple[int, ...], m: int, learning_rate: float, momentum: float):
        self.a_ones = [np.ones((s + 1, m)) for s in layers[:-1]]
        self.a = [a[:-1] for a in self.a_ones]  # a[0] the inputs, a[l] hidden layer l
        self.delta = [np.empty((s, m)) for s in layers[1:]]  # delta[-1]: the output layer
        self.fprime = [np.empty((s, m)) for s in layers[1:]]
        self.m = m
        c = learning_rate / m
        # [theta'; v'] = update @ [theta; v; g]: v' = momentum v - c g, theta' = theta + v'
        self.update = np.array([[1.0, momentum, -c], [0.0, momentum, -c]])
        self.x: np.ndarray | None = None  # the inputs now in a[0]
        self.y_T = np.empty((layers[-1], m))


class _DeltaRule:
    """The generalised delta rule with momentum (Rumelhart, Hinton & Williams, "Learning
    internal representations by error propagation", Parallel Distributed Processing vol. 1,
    ch. 8, 1986), the paper's training of its neural controller (docs/paper.md, section 5).

    On a batch of m samples, with e = net(x) - y (scaled units):

    - forward: z_l = W_l' [a_(l-1); 1], a_l = f(z_l);
    - output error signal: delta_L = e * f_out'(z_L);
    - back-propagated: delta_l = f'(z_l) * (W_(l+1) delta_(l+1)) (the bias row dropped);
    - gradient of E = 1/2 sum e^2 (+ alpha/2 |W|^2): g_l = [a_(l-1); 1] delta_l';
    - momentum: v <- momentum v - (learning_rate / m) g, then theta <- theta + v.

    The weights live in two `_Slot`s: an update reads `current` and writes `spare`, then the
    two swap, so the weights before the last update (`previous`) survive for the divergence
    check at no cost.
    """

    def __init__(self, net: BPNet, theta: np.ndarray) -> None:
        self.layers = net.layers
        hidden, out = _activation(net.activation), _activation(net.output)
        self.f, self.f_prime = hidden.f, None if hidden.linear else hidden.prime
        self.f_out, self.f_out_prime = (None, None) if out.linear else (out.f, out.prime)
        self.learning_rate, self.momentum = float(net.learning_rate), float(net.momentum)
        self.decay = net.alpha * net._weight_mask() if net.alpha > 0 else None
        self.current, self.spare = _Slot(net), _Slot(net)
        self.current.theta[:] = theta
        self.spare.theta[:] = theta
        self.batches: dict[int, _Batch] = {}
        self.batch: _Batch | None = None  # the last one used
        self.forward = range(len(net.layers) - 2)  # the hidden layers' indices
        self.backward = range(len(net.layers) - 2, 0, -1)

    @property
    def theta(self) -> np.ndarray:
        """The weights now (a view: copy to keep)."""
        return self.current.theta

    @property
    def previous(self) -> np.ndarray:
        """The weights before the last update (a view)."""
        return self.spare.theta

    def step(self, x: np.ndarray, y: np.ndarray) -> float:
        """One update on the batch (x (m, n_in), y (m, n_out)); returns the batch's sum of
        squared errors at the weights before the update, and makes no update when it is not
        finite."""
        m = x.shape[0]
        b = self.batch
        if b is None or b.m != m:  # the buffers of the batch size: made once per size
            b = self.batches.get(m)
            if b is None:
                b = self.batches[m] = _Batch(self.layers, m, self.learning_rate, self.momentum)
            self.batch = b
        if b.x is not x:  # the full batch is loaded once
            b.a[0][...] = x.T
            b.y_T[...] = y.T
            b.x = x
        W = self.current
        a, a_ones, delta, fprime = b.a, b.a_ones, b.delta, b.fprime
        last = len(delta) - 1
        f, f_prime, f_out, f_out_prime = self.f, self.f_prime, self.f_out, self.f_out_prime
        W_T, W_in, grad = W.W_T, W.W_in, W.grad
        for i in self.forward:  # hidden layers: z = W' [a; 1], a = f(z)
            np.dot(W_T[i], a_ones[i], out=a[i + 1])
            f(a[i + 1], out=a[i + 1])
        e = delta[last]
        np.dot(W_T[last], a_ones[last], out=e)
        if f_out is not None:
            f_out(e, out=e)
            f_out_prime(e, fprime[last])
        np.subtract(e, b.y_T, out=e)  # e = net(x) - y
        sse = float(np.vdot(e, e))
        if not sse < 1e300:  # NaN, inf or absurd: no update
            return sse
        if f_out is not None:
            np.multiply(e, fprime[last], out=e)  # delta_L = e f_out'
        for i in self.backward:  # back-propagation
            np.dot(a_ones[i], delta[i].T, out=grad[i])  # g_i = [a; 1] delta_i'
            np.dot(W_in[i], delta[i], out=delta[i - 1])  # then times f'(z): delta_(i-1)
            if f_prime is not None:
                np.multiply(delta[i - 1], f_prime(a[i], fprime[i - 1]), out=delta[i - 1])
        np.dot(a_ones[0], delta[0].T, out=grad[0])
        if self.decay is not None:
            W.rows[2] += self.decay * W.rows[0]
        np.dot(b.update, W.rows, out=self.spare.rows[:2])  # momentum step into the spare
        self.current, self.spare = self.spare, self.current
        return sse


# --------------------------------------------------------------------------- the model


class BPNet:
    """A fully connected feedforward network trained by backprop or Levenberg-Marquardt.

    Parameters
    ----------
    layers : sizes (n_inputs, hidden..., n_outputs), e.g. (3, 10, 10, 4), the paper's net
        for part A (Kx, Ky, theta -> th1..th4); (2, 10, 10, 4) for part B.
    activation : hidden units, one of "sigmoid" (the paper's), "tanh", "relu", "linear".
    output : "linear" (default) or "sigmoid" (targets scaled into [0.1, 0.9], the classic
        form).
    optimizer : "delta" (generalised delta rule with momentum) or "lm" (Levenberg-Marquardt).
    learning_rate, momentum : the delta rule's eta and alpha.
    epochs : passes over the data for "delta"; maximum iterations for "lm". None (default)
        means 20000 for "delta" (the paper's count) and 100 for "lm".
    batch : "full" (one update per epoch), "online" (one per sample) or a mini-batch size.
    tol : stop once the training MSE (scaled units) is <= tol.
    alpha : L2 penalty on the weights (not biases).
    scale : standardise inputs and scale targets inside (default True). With False the net
        sees the raw numbers (used by hand-worked tests).
    max_weight : |w| above this counts as divergence (delta); "lm" refuses such steps.
    random_state : seed (int) or None; turned into np.random.default_rng inside `fit`.

    Attributes after `fit` (or `load`)
    ----------------------------------
    theta_ : all weights and biases, flat (n_params_,), scaled units.
    coefs_, intercepts_ : per-layer views into theta_, shapes (n_in, n_out) and (n_out,).
    x_offset_, x_scale_, y_offset_, y_scale_ : the scalers, x_s = (x - x_offset_) / x_scale_.
    loss_curve_ : training MSE per epoch (scaled units), accumulated over warm starts.
    n_iter_ : len(loss_curve_).
    stop_reason_ : "epochs", "tol", "callback", "step" / "gradient" / "damping" (lm).
    input_names_, output_names_ : column names, when given to `fit`.
    """

    def __init__(
        self,
        layers: Sequence[int] = (3, 10, 10, 4),
        activation: str = "sigmoid",
        output: str = "linear",
        optimizer: str = "delta",
        learning_rate: float = 0.2,
        momentum: float = 0.9,
        epochs: int | None = None,
        batch: str | int = "full",
        tol: float = 0.0,
        alpha: float = 0.0,
        scale: bool = True,
        max_weight: float = 1e6,
        random_state: int | None = None,
    ) -> None:
        self.layers = tuple(int(n) for n in layers)
        self.activation = activation
        self.output = output
        self.optimizer = optimizer
        self.learning_rate = learning_rate
        self.momentum = momentum
        self.epochs = epochs
        self.batch = batch
        self.tol = tol
        self.alpha = alpha
        self.scale = scale
        self.max_weight = max_weight
        self.random_state = random_state

    # ----------------------------------------------------------------- parameters

    def get_params(self) -> dict[str, Any]:
        """The hyperparameters as a JSON-serialisable dict (for `BPNet(**params)`)."""
        return {
            "layers": list(self.layers),
            "activation": self.activation,
            "output": self.output,
            "optimizer": self.optimizer,
            "learning_rate": float(self.learning_rate),
            "momentum": float(self.momentum),
            "epochs": None if self.epochs is None else int(self.epochs),
            "batch": self.batch,
            "tol": float(self.tol),
            "alpha": float(self.alpha),
            "scale": bool(self.scale),
            "max_weight": float(self.max_weight),
            "random_state": self.random_state,
        }

    def _check_params(self) -> None:
        if len(self.layers) < 2 or any(n < 1 for n in self.layers):
            raise ValueError(f"layers must be >= 2 positive sizes, got {self.layers}")
        if self.activation not in ACTIVATIONS:
            raise ValueError(f"activation must be one of {ACTIVATIONS}, got {self.activation!r}")
        if self.output not in OUTPUTS:
            raise ValueError(f"output must be one of {OUTPUTS}, got {self.output!r}")
        if self.optimizer not in OPTIMIZERS:
            raise ValueError(f"optimizer must be one of {OPTIMIZERS}, got {self.optimizer!r}")
        if self.epochs is not None and not (
            isinstance(self.epochs, int | np.integer) and self.epochs >= 0
        ):
            raise ValueError(f"epochs must be an integer >= 0, got {self.epochs!r}")
        if not (math.isfinite(self.learning_rate) and self.learning_rate > 0):
            raise ValueError(f"learning_rate must be > 0, got {self.learning_rate}")
        if not (math.isfinite(self.momentum) and 0 <= self.momentum < 1):
            raise ValueError(f"momentum must be in [0, 1), got {self.momentum}")
        if not (math.isfinite(self.alpha) and self.alpha >= 0):
            raise ValueError(f"alpha must be >= 0, got {self.alpha}")
        if not (math.isfinite(self.tol) and self.tol >= 0):
            raise ValueError(f"tol must be >= 0, got {self.tol}")
        if self.batch not in ("full", "online") and not (
            isinstance(self.batch, int | np.integer)
            and not isinstance(self.batch, bool)
            and self.batch >= 1
        ):
            raise ValueError(f"batch must be 'full', 'online' or an int >= 1, got {self.batch!r}")

    def resolved_epochs(self) -> int:
        """The epochs (delta) or iterations (lm) `fit` will run: `epochs`, or the optimizer's
        default when it is None."""
        if self.epochs is None:
            return DEFAULT_EPOCHS[self.optimizer]
        return int(self.epochs)

    # ----------------------------------------------------------------- layout

    def _shapes(self) -> list[tuple[int, int]]:
        return [(a + 1, b) for a, b in zip(self.layers[:-1], self.layers[1:], strict=True)]

    def _views(self, flat: np.ndarray) -> list[np.ndarray]:
        """Per-layer (n_in + 1, n_out) views into a flat parameter vector."""
        views, off = [], 0
        for r, c in self._shapes():
            views.append(flat[off : off + r * c].reshape(r, c))
            off += r * c
        return views

    @property
    def n_params_(self) -> int:
        """Number of weights and biases."""
        return sum(r * c for r, c in self._shapes())

    def _weight_mask(self) -> np.ndarray:
        """1 for weights, 0 for biases (the L2 penalty's mask), flat."""
        mask = np.ones(self.n_params_)
        for v in self._views(mask):
            v[-1] = 0.0
        return mask

    @property
    def coefs_(self) -> list[np.ndarray]:
        """Weight matrices, layer by layer, shape (n_in, n_out), in scaled units (views)."""
        self._check_fitted()
        return [w[:-1] for w in self._views(self.theta_)]

    @property
    def intercepts_(self) -> list[np.ndarray]:
        """Bias vectors, layer by layer, shape (n_out,) (views)."""
        self._check_fitted()
        return [w[-1] for w in self._views(self.theta_)]

    def set_weights(self, coefs: Sequence[np.ndarray], intercepts: Sequence[np.ndarray]) -> BPNet:
        """Set the weights (scaled units) by hand, e.g. before `fit(..., warm_start=True)`.

        Scalers not yet fitted become the identity. Returns self.
        """
        self._check_params()
        theta = np.zeros(self.n_params_)
        for v, w, b, (r, c) in zip(
            self._views(theta), coefs, intercepts, self._shapes(), strict=True
        ):
            w = np.asarray(w, dtype=float)
            b = np.asarray(b, dtype=float)
            if w.shape != (r - 1, c) or b.shape != (c,):
                raise ValueError(
                    f"layer weights must be {(r - 1, c)} and bias {(c,)}, got "
                    f"{w.shape} and {b.shape}"
                )
            v[:-1] = w
            v[-1] = b
        self.theta_ = theta
        if not hasattr(self, "x_scale_"):
            self.x_offset_ = np.zeros(self.layers[0])
            self.x_scale_ = np.ones(self.layers[0])
            self.y_offset_ = np.zeros(self.layers[-1])
            self.y_scale_ = np.ones(self.layers[-1])
        if not hasattr(self, "loss_curve_"):
            self.loss_curve_ = []
            self.n_iter_ = 0
        return self

    def _init_theta(self, rng: np.random.Generator) -> np.ndarray:
        """Glorot-uniform weights, bound sqrt(6 / (fan_in + fan_out)) (sqrt(2 / ...) into
        sigmoid units, as scikit-learn does); zero biases."""
        theta = np.zeros(self.n_params_)
        for i, v in enumerate(self._views(theta)):
            fan_in, fan_out = v.shape[0] - 1, v.shape[1]
            hidden_act = self.activation if i < len(self.layers) - 2 else self.output
            k = 2.0 if hidden_act == "sigmoid" else 6.0
            bound = math.sqrt(k / (fan_in + fan_out))
            v[:-1] = rng.uniform(-bound, bound, size=(fan_in, fan_out))
        return theta

    # ----------------------------------------------------------------- data checks

    def _check_fitted(self) -> None:
        if not hasattr(self, "theta_"):
            raise NotFittedError("this BPNet is not fitted yet: call fit(X, Y) or load a model")

    def _check_X(self, X: Any, name: str = "X") -> np.ndarray:
        try:
            X = np.asarray(X, dtype=float)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{name} must be numeric: {exc}") from None
        if X.ndim == 1:
            X = X[:, None] if self.layers[0] == 1 else X[None, :]
        if X.ndim != 2:
            raise ValueError(f"{name} must be 2-D (n_samples, n_features), got shape {X.shape}")
        if X.shape[1] != self.layers[0]:
            raise ValueError(
                f"{name} has {X.shape[1]} columns but the net has {self.layers[0]} inputs "
                f"(layers={self.layers})"
            )
        if not np.isfinite(X).all():
            bad = np.argwhere(~np.isfinite(X))[0]
            raise ValueError(f"{name} has a NaN or inf value at row {bad[0]}, column {bad[1]}")
        return X

    def _check_Y(self, Y: Any, n: int) -> np.ndarray:
        try:
            Y = np.asarray(Y, dtype=float)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"Y must be numeric: {exc}") from None
        if Y.ndim == 1:
            Y = Y[:, None] if self.layers[-1] == 1 else Y[None, :]
        if Y.ndim != 2 or Y.shape[1] != self.layers[-1]:
            raise ValueError(
                f"Y must have shape (n_samples, {self.layers[-1]}) for layers={self.layers}, "
                f"got {Y.shape}"
            )
        if Y.shape[0] != n:
            raise ValueError(f"X has {n} rows but Y has {Y.shape[0]}")
        if not np.isfinite(Y).all():
            bad = np.argwhere(~np.isfinite(Y))[0]
            raise ValueError(f"Y has a NaN or inf value at row {bad[0]}, column {bad[1]}")
        return Y

    # ----------------------------------------------------------------- scaling

    def _fit_scalers(self, X: np.ndarray, Y: np.ndarray) -> tuple[np.ndarray, ...]:
        if not self.scale:
            return (
                np.zeros(X.shape[1]),
                np.ones(X.shape[1]),
                np.zeros(Y.shape[1]),
                np.ones(Y.shape[1]),
            )
        x_off = X.mean(axis=0)
        x_sc = X.std(axis=0)
        x_sc[x_sc <= 1e-12 * np.maximum(1.0, np.abs(x_off))] = 1.0
        if self.output == "sigmoid":
            lo, hi = Y.min(axis=0), Y.max(axis=0)
            span = hi - lo
            span[span <= 1e-12 * np.maximum(1.0, np.abs(lo))] = 1.0
            y_sc = span / (_SIGMOID_HI - _SIGMOID_LO)
            y_off = lo - _SIGMOID_LO * y_sc
        else:
            y_off = Y.mean(axis=0)
            y_sc = Y.std(axis=0)
            y_sc[y_sc <= 1e-12 * np.maximum(1.0, np.abs(y_off))] = 1.0
        return x_off, x_sc, y_off, y_sc

    def _rescale_for_warm_start(self, scalers: tuple[np.ndarray, ...]) -> None:
        """Re-fit the scalers on new data without changing the function the net computes.

        Inputs: x_old = (x - m)/s = (x_new s' + m' - m)/s, so W1 <- diag(s'/s) W1 and
        b1 <- b1 + ((m' - m)/s) W1. Linear outputs: out_new = (out sy + my - my')/sy'.
        Sigmoid outputs keep their old target scaling (no exact transform exists).
        """
        x_off, x_sc, y_off, y_sc = scalers
        views = self._views(self.theta_)
        W1 = views[0]
        shift = (x_off - self.x_offset_) / self.x_scale_
        W1[-1] += shift @ W1[:-1]
        W1[:-1] *= (x_sc / self.x_scale_)[:, None]
        self.x_offset_, self.x_scale_ = x_off, x_sc
        if self.output == "linear":
            WL = views[-1]
            WL *= (self.y_scale_ / y_sc)[None, :]
            WL[-1] += (self.y_offset_ - y_off) / y_sc
            self.y_offset_, self.y_scale_ = y_off, y_sc

    def _scale_X(self, X: np.ndarray) -> np.ndarray:
        return (X - self.x_offset_) / self.x_scale_

    def _scale_Y(self, Y: np.ndarray) -> np.ndarray:
        return (Y - self.y_offset_) / self.y_scale_

    # ----------------------------------------------------------------- forward / backward

    def _forward(self, theta: np.ndarray, Xs: np.ndarray) -> list[np.ndarray]:
        """Activations of every layer (the input first), scaled units; not augmented."""
        acts = [Xs]
        views = self._views(theta)
        for i, W in enumerate(views):
            z = acts[-1] @ W[:-1] + W[-1]
            name = self.activation if i < len(views) - 1 else self.output
            _activation(name).f(z, out=z)
            acts.append(z)
        return acts

    def _objective_grad(
        self, theta: np.ndarray, Xs: np.ndarray, Ys: np.ndarray
    ) -> tuple[float, np.ndarray]:
        """E(theta) = 1/(2N) sum e^2 + alpha/(2N) |W|^2 and its gradient (flat), by
        backprop; scaled units. The reference the fast loops and tests check against."""
        n = Xs.shape[0]
        acts = self._forward(theta, Xs)
        e = acts[-1] - Ys
        mask = self._weight_mask()
        E = (
            0.5 * float(np.vdot(e, e)) / n
            + 0.5 * self.alpha * float(np.sum((mask * theta) ** 2)) / n
        )
        grad = np.zeros_like(theta)
        gviews = self._views(grad)
        views = self._views(theta)
        d = np.empty_like(e)
        _activation(self.output).prime(acts[-1], d)
        delta = e * d / n
        for i in range(len(views) - 1, -1, -1):
            gviews[i][:-1] = acts[i].T @ delta
            gviews[i][-1] = delta.sum(axis=0)
            if i > 0:
                fp = np.empty_like(acts[i])
                _activation(self.activation).prime(acts[i], fp)
                delta = (delta @ views[i][:-1].T) * fp
        grad += self.alpha * mask * theta / n
        return E, grad

    def _residuals_jacobian(
        self, theta: np.ndarray, Xs: np.ndarray, Ys: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Residuals r = net(x) - y flattened row-major over (sample, output), shape (N*K,),
        and their exact Jacobian d r / d theta, shape (N*K, n_params). With Ys None, r is the
        raw output."""
        acts = self._forward(theta, Xs)
        views = self._views(theta)
        n, k = acts[-1].shape
        J = np.empty((n, k, self.n_params_))
        fo = np.empty_like(acts[-1])
        _activation(self.output).prime(acts[-1], fo)
        D = np.zeros((n, k, k))
        idx = np.arange(k)
        D[:, idx, idx] = fo  # d out_k / d z_L,j = delta_kj f'(z_L,k)
        offs = np.cumsum([0] + [r * c for r, c in self._shapes()])
        for i in range(len(views) - 1, -1, -1):
            a = acts[i]
            r, c = views[i].shape
            blk = J[:, :, offs[i] : offs[i + 1]].reshape(n, k, r, c)
            np.multiply(a[:, None, :, None], D[:, :, None, :], out=blk[:, :, :-1, :])
            blk[:, :, -1, :] = D
            if i > 0:
                fp = np.empty_like(a)
                _activation(self.activation).prime(a, fp)
                D = (D @ views[i][:-1].T) * fp[:, None, :]
        out = acts[-1] if Ys is None else acts[-1] - Ys
        return out.reshape(-1), J.reshape(n * k, -1)

    def _normal_equations(
        self, theta: np.ndarray, Xs: np.ndarray, Ys: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, float]:
        """J'J (n_params, n_params), J'r (n_params,) and |r|^2 for the data residuals, using
        the output layer's structure: residual (n, k) depends on the last layer's column k
        only, so its J'J block is block-diagonal and never formed from zeros. Same result as
        `_residuals_jacobian` (checked in the tests), about twice as fast."""
        acts = self._forward(theta, Xs)
        views = self._views(theta)
        n, k = acts[-1].shape
        e = acts[-1] - Ys
        fo = np.empty_like(e)
        _activation(self.output).prime(acts[-1], fo)
        a = np.concatenate([acts[-2], np.ones((n, 1))], axis=1)  # (n, h + 1)
        h1 = a.shape[1]
        p = self.n_params_
        p_h = p - h1 * k
        A = np.zeros((p, p))
        g = np.zeros(p)
        # last layer: params (i, j) at p_h + i k + j
        fr = fo * e
        g[p_h:] = (a.T @ fr).reshape(-1)
        LL = A[p_h:, p_h:].reshape(h1, k, h1, k)
        for j in range(k):
            LL[:, j, :, j] = (a * (fo[:, j, None] ** 2)).T @ a
        if p_h:
            H = np.empty((n, k, p_h))
            offs = np.cumsum([0] + [r * c for r, c in self._shapes()[:-1]])
            fp = np.empty_like(acts[-2])
            _activation(self.activation).prime(acts[-2], fp)
            D = fo[:, :, None] * views[-1][:-1].T[None, :, :] * fp[:, None, :]
            for i in range(len(views) - 2, -1, -1):
                ai = acts[i]
                r, c = views[i].shape
                blk = H[:, :, offs[i] : offs[i + 1]].reshape(n, k, r, c)
                np.multiply(ai[:, None, :, None], D[:, :, None, :], out=blk[:, :, :-1, :])
                blk[:, :, -1, :] = D
                if i > 0:
                    fpi = np.empty_like(ai)
                    _activation(self.activation).prime(ai, fpi)
                    D = (D @ views[i][:-1].T) * fpi[:, None, :]
            H2 = H.reshape(n * k, p_h)
            A[:p_h, :p_h] = H2.T @ H2
            g[:p_h] = H2.T @ e.reshape(-1)
            HL = A[:p_h, p_h:].reshape(p_h, h1, k)
            for j in range(k):
                HL[:, :, j] = (H[:, j, :] * fo[:, j, None]).T @ a
            A[p_h:, :p_h] = A[:p_h, p_h:].T
        return A, g, float(np.vdot(e, e))

    # ----------------------------------------------------------------- fit

    def fit(
        self,
        X: Any,
        Y: Any,
        *,
        warm_start: bool = False,
        callback: Callback | None = None,
        input_names: Sequence[str] | None = None,
        output_names: Sequence[str] | None = None,
    ) -> BPNet:
        """Train on X (n_samples, n_inputs) and Y (n_samples, n_outputs), in the caller's
        units (pixels, degrees). Returns self.

        warm_start : continue from the current weights (retraining as experience grows);
            the scalers are re-fitted to the new data without changing the net's function.
        callback : called as `callback(epoch, mse)` after every epoch (every LM iteration),
            epoch counting from 1 in this call; returning True stops training early.

        ``loss_curve_`` and ``n_iter_`` accumulate over warm starts (as in scikit-learn).
        input_names, output_names : optional column names kept with the model.

        Raises ValueError for bad data, TrainingDivergedError (the net keeps its last good
        weights) when the loss becomes NaN/inf or the weights explode.
        """
        self._check_params()
        X = self._check_X(X)
        Y = self._check_Y(Y, X.shape[0])
        if X.shape[0] < (2 if self.scale else 1):
            raise ValueError(
                f"fit needs at least 2 samples (to fit the input and target scaling), got "
                f"{X.shape[0]}"
            )
        rng = np.random.default_rng(self.random_state)
        scalers = self._fit_scalers(X, Y)
        if warm_start and hasattr(self, "theta_"):
            if self.theta_.shape != (self.n_params_,):
                raise ValueError(
                    f"warm_start: the current weights do not match layers={self.layers}"
                )
            self._rescale_for_warm_start(scalers)
            curve = list(self.loss_curve_)
        else:
            self.x_offset_, self.x_scale_, self.y_offset_, self.y_scale_ = scalers
            self.theta_ = self._init_theta(rng)
            curve = []
        if input_names is not None:
            self.input_names_ = [str(s) for s in input_names]
        if output_names is not None:
            self.output_names_ = [str(s) for s in output_names]
        Xs = np.ascontiguousarray(self._scale_X(X))
        Ys = np.ascontiguousarray(self._scale_Y(Y))
        self.stop_reason_ = "epochs"
        try:
            with _one_blas_thread(), np.errstate(all="ignore"):
                if self.optimizer == "lm":
                    self._fit_lm(Xs, Ys, curve, callback)
                else:
                    self._fit_delta(Xs, Ys, curve, callback, rng)
        finally:
            self.loss_curve_ = curve
            self.n_iter_ = len(curve)
        return self

    def _diverged(self, epoch: int, loss: float, good: np.ndarray) -> TrainingDivergedError:
        self.theta_ = good.copy()
        what = f"loss {loss}" if not math.isfinite(loss) else "weights above max_weight"
        hint = (
            f"lower learning_rate (now {self.learning_rate}) or momentum (now {self.momentum})"
            if self.optimizer == "delta"
            else "use more samples or a larger alpha"
        )
        return TrainingDivergedError(
            f"training diverged at epoch {epoch} ({what}): {hint}; the net keeps its last good "
            "weights"
        )

    def _fit_delta(
        self,
        Xs: np.ndarray,
        Ys: np.ndarray,
        curve: list[float],
        callback: Callback | None,
        rng: np.random.Generator,
    ) -> None:
        """Train by the generalised delta rule with momentum (see `_DeltaRule`): one update per
        batch, the batches of an epoch in a fresh random order (full batch: no shuffling).
        Appends each epoch's MSE (before its updates) to `curve`; leaves the result in
        theta_. Raises TrainingDivergedError (keeping the last good weights) on a NaN/inf
        loss or weights above max_weight; an interruption keeps the weights reached."""
        n = Xs.shape[0]
        if self.batch == "full":
            size = n
        elif self.batch == "online":
            size = 1
        else:
            size = min(int(self.batch), n)
        rule = _DeltaRule(self, self.theta_)
        per_output = 1.0 / (n * self.layers[-1])  # sum of squares -> mean over samples, outputs
        max_w = float(self.max_weight)
        checkpoint = self.theta_.copy()  # the last weights that passed the weight check

        def last_good() -> np.ndarray:
            """The weights before the last update if sane, else the checkpoint."""
            prev = rule.previous
            ok = np.isfinite(prev).all() and float(np.max(np.abs(prev))) <= max_w
            return prev if ok else checkpoint

        start = len(curve)
        try:
            for epoch in range(start, start + self.resolved_epochs()):
                if size == n:
                    sse = rule.step(Xs, Ys)
                else:
                    order = rng.permutation(n)
                    sse = 0.0
                    for s in range(0, n, size):
                        batch = order[s : s + size]
                        sse += rule.step(Xs[batch], Ys[batch])
                        if not sse < 1e300:
                            break
                mse = sse * per_output
                if not mse < 1e300:  # NaN, inf or absurd
                    raise self._diverged(epoch, mse, last_good())
                curve.append(mse)
                if epoch % 32 == 0:  # the weight check, cheap enough every 32 epochs
                    if not float(np.max(np.abs(rule.theta))) <= max_w:
                        raise self._diverged(epoch, mse, checkpoint)
                    checkpoint[:] = rule.theta
                if mse <= self.tol:
                    self.stop_reason_ = "tol"
                    break
                if callback is not None and callback(epoch - start + 1, mse):
                    self.stop_reason_ = "callback"
                    break
            theta = rule.theta
            if not np.isfinite(theta).all() or not float(np.max(np.abs(theta))) <= max_w:
                raise self._diverged(len(curve), float("nan"), last_good())
            self.theta_ = theta.copy()
        except TrainingDivergedError:
            raise
        except BaseException:
            self.theta_ = rule.theta.copy()  # interrupted: keep the weights reached
            raise

    def _fit_lm(
        self, Xs: np.ndarray, Ys: np.ndarray, curve: list[float], callback: Callback | None
    ) -> None:
        """Levenberg-Marquardt with Nielsen's damping update (Madsen, Nielsen & Tingleff,
        "Methods for non-linear least squares problems", 2004, alg. 3.16), on
        F = 1/2 |e|^2 + alpha/2 |W|^2. Solves (J'J + alpha M + mu I) h = -g; with fewer
        residuals than parameters (and alpha = 0) the equivalent dual form
        h = -J' (J J' + mu I)^-1 r, which is smaller."""
        from scipy.linalg import cho_factor, cho_solve

        theta = self.theta_
        n, k = Ys.shape
        p = theta.size
        alpha = float(self.alpha)
        mask = self._weight_mask()
        dual = alpha == 0.0 and n * k < p

        def system(th: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, float]:
            """(matrix, gradient, J or None, F, mse) at th."""
            if dual:
                r, J = self._residuals_jacobian(th, Xs, Ys)
                sse = float(np.vdot(r, r))
                return J @ J.T, J.T @ r, (J, r), 0.5 * sse, sse / (n * k)
            M, gg, sse = self._normal_equations(th, Xs, Ys)
            if alpha > 0:
                M[np.diag_indices(p)] += alpha * mask
                gg += alpha * mask * th
            pen = alpha * float(np.sum((mask * th) ** 2))
            return M, gg, None, 0.5 * (sse + pen), sse / (n * k)

        def cost(th: np.ndarray) -> tuple[float, float]:
            e = self._forward(th, Xs)[-1] - Ys
            sse = float(np.vdot(e, e))
            pen = alpha * float(np.sum((mask * th) ** 2))
            return 0.5 * (sse + pen), sse / (n * k)

        A, g, Jr, F, mse = system(theta)
        mu = 1e-3 * float(np.max(np.diag(A))) if A.size else 1e-3
        mu = max(mu, 1e-12)
        nu = 2.0
        eye = np.eye(A.shape[0])
        start = len(curve)
        F_new = math.inf
        for it in range(start, start + self.resolved_epochs()):
            if not math.isfinite(mse):
                raise self._diverged(it, mse, theta)
            curve.append(mse)
            if mse <= self.tol:
                self.stop_reason_ = "tol"
                break
            if float(np.max(np.abs(g))) <= 1e-15:
                self.stop_reason_ = "gradient"
                break
            try:  # A + mu I is symmetric positive definite: Cholesky
                rhs = Jr[1] if Jr is not None else g
                sol = cho_solve(cho_factor(A + mu * eye, check_finite=False), rhs,
                                check_finite=False)  # fmt: skip
                h = -(Jr[0].T @ sol) if Jr is not None else -sol
            except (np.linalg.LinAlgError, ValueError):
                h = None
            rho = -1.0
            if h is not None and np.isfinite(h).all():
                if float(np.linalg.norm(h)) <= 1e-12 * (float(np.linalg.norm(theta)) + 1e-12):
                    self.stop_reason_ = "step"
                    break
                th_new = theta + h
                F_new, _ = cost(th_new)
                pred = 0.5 * float(h @ (mu * h - g))  # L(0) - L(h) > 0
                if pred > 0 and math.isfinite(F_new):
                    rho = (F - F_new) / pred
            if rho > 0 and float(np.max(np.abs(th_new))) <= self.max_weight:
                theta[:] = th_new
                A, g, Jr, F, mse = system(theta)
                mu *= max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3)
                nu = 2.0
            else:
                mu *= nu
                nu *= 2.0
                if mu > 1e20:
                    self.stop_reason_ = "damping"
                    break
            if callback is not None and callback(it - start + 1, mse):
                self.stop_reason_ = "callback"
                break

    # ----------------------------------------------------------------- predict

    def predict(self, X: Any) -> np.ndarray:
        """Outputs for X (n_samples, n_inputs) in the targets' units, shape
        (n_samples, n_outputs); a 1-D X is one sample and gives shape (1, n_outputs)."""
        self._check_fitted()
        X = self._check_X(X)
        out = self._forward(self.theta_, self._scale_X(X))[-1]
        return out * self.y_scale_ + self.y_offset_

    def score_mse(self, X: Any, Y: Any) -> float:
        """Mean squared error of predict(X) against Y, in the targets' units squared."""
        P = self.predict(X)
        Y = self._check_Y(Y, P.shape[0])
        return float(np.mean((P - Y) ** 2))

    # ----------------------------------------------------------------- persistence

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the model to `path` (.npz plus JSON header, atomic, checksummed)."""
        from empirobot.modelfile import save_model

        self._check_fitted()
        params = self.get_params()
        params["input_names"] = getattr(self, "input_names_", None)
        params["output_names"] = getattr(self, "output_names_", None)
        params["stop_reason"] = getattr(self, "stop_reason_", None)
        arrays = {
            "theta": self.theta_,
            "x_offset": self.x_offset_,
            "x_scale": self.x_scale_,
            "y_offset": self.y_offset_,
            "y_scale": self.y_scale_,
            "loss_curve": np.asarray(self.loss_curve_, dtype=float),
        }
        return save_model(path, MODEL_KIND, MODEL_VERSION, params, arrays)

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> BPNet:
        """Read a model written by `save`; raises ModelFileError for a bad file."""
        from empirobot.errors import ModelFileError
        from empirobot.modelfile import load_model

        params, arrays = load_model(path, MODEL_KIND, MODEL_VERSION)
        extra = {k: params.pop(k, None) for k in ("input_names", "output_names", "stop_reason")}
        try:
            net = cls(**params)
            net._check_params()
            need = {"theta", "x_offset", "x_scale", "y_offset", "y_scale", "loss_curve"}
            if not need <= set(arrays):
                raise ValueError(f"missing arrays {sorted(need - set(arrays))}")
            if arrays["theta"].shape != (net.n_params_,):
                raise ValueError("weights do not match the layer sizes")
        except (TypeError, ValueError) as exc:
            raise ModelFileError(f"{path}: not a valid bpnet model ({exc})") from None
        net.theta_ = np.array(arrays["theta"], dtype=float)
        net.x_offset_ = np.array(arrays["x_offset"], dtype=float)
        net.x_scale_ = np.array(arrays["x_scale"], dtype=float)
        net.y_offset_ = np.array(arrays["y_offset"], dtype=float)
        net.y_scale_ = np.array(arrays["y_scale"], dtype=float)
        net.loss_curve_ = [float(v) for v in arrays["loss_curve"]]
        net.n_iter_ = len(net.loss_curve_)
        if extra["input_names"] is not None:
            net.input_names_ = list(extra["input_names"])
        if extra["output_names"] is not None:
            net.output_names_ = list(extra["output_names"])
        if extra["stop_reason"] is not None:
            net.stop_reason_ = extra["stop_reason"]
        return net

    def __repr__(self) -> str:
        return (
            f"BPNet(layers={self.layers}, activation={self.activation!r}, "
            f"optimizer={self.optimizer!r})"
        )
