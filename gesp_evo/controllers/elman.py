"""The nn2 "modified Elman" network NIPES evolves (docs/arena.md, "The controller"), and a feed-forward
variant, as callable policies over a flat parameter vector.

Elman (default sizes 2 sensors + bias input -> 8 hidden with 8 context units -> 4 outputs):

* weights (148): input+bias -> hidden ``W_ih`` (8 x 3), hidden -> output ``W_ho`` (4 x 8),
  hidden_k -> context_k ``w_hc`` (8), context self-loops ``w_cc`` (8), context -> hidden
  ``W_ch`` (8 x 8), bias input -> context ``w_bc`` (8), bias input -> output ``w_bo`` (4);
* biases (23): one per neuron, input units included (nn2 keeps them; they have no effect because
  input units are fixed), then hidden, context, output.

The flat vector holds them in exactly that order (all weights, then all biases; matrices
row-major, row = target unit), 171 numbers. nn2's own order follows boost edge iteration, which
CMA-ES does not care about; what matters is the count and the semantics.

Update (synchronous, one step per layer; every non-input unit reads its sources' *previous*
outputs; input units hold the current sensors and the bias input)::

    h_t = phi(W_ih [s_t; b] + W_ch c_{t-1} + b_h)
    c_t = phi(w_hc * h_{t-1} + w_cc * c_{t-1} + w_bc b + b_c)
    o_t = phi(W_ho h_{t-1} + w_bo b + b_o)

with ``phi(x) = 2 / (1 + exp(-x)) - 1 = tanh(x / 2)`` and all states 0 after ``reset()``. So a
sensor reading reaches the wheels one step later, and the first output is ``phi(w_bo b + b_o)``.
``b`` is the bias input (1.0; ``bias_input=0`` gives the ablation docs/arena.md describes). Outputs lie in
(-1, 1); the arena env multiplies them by the wheel's max speed (10 rad/s).

The feed-forward option (``recurrent=False``) drops the context units and their weights and
propagates within the step: ``h_t = phi(W_ih [s_t; b] + b_h)``, ``o_t = phi(W_ho h_t + w_bo b +
b_o)``; its vector is ``W_ih, W_ho, w_bo`` then biases ``(inputs, hidden, outputs)``.
"""

from __future__ import annotations

import numpy as np


def elman_n_params(n_in: int = 2, n_hidden: int = 8, n_out: int = 4, recurrent: bool = True
                   ) -> int:
    """Length of the flat parameter vector (171 for the defaults)."""
    n_units_in = n_in + 1
    if recurrent:
        weights = (n_units_in * n_hidden + n_hidden * n_out + n_hidden + n_hidden
                   + n_hidden * n_hidden + n_hidden + n_out)
        biases = n_units_in + n_hidden + n_hidden + n_out
    else:
        weights = n_units_in * n_hidden + n_hidden * n_out + n_out
        biases = n_units_in + n_hidden + n_out
    return weights + biases


class Elman:
    """An Elman (or feed-forward) controller: ``policy(obs) -> action`` with ``reset()``.

    Args:
        params: flat parameter vector of length ``n_params`` (used as given, unclipped, like
            NIPES' CMA samples); copied, so later changes to the caller's array do not leak in.
        n_in, n_hidden, n_out: layer sizes (sensors, hidden = context, wheels).
        recurrent: False for the feed-forward variant.
        bias_input: value of the constant bias input unit.
    """

    def __init__(self, params: np.ndarray, n_in: int = 2, n_hidden: int = 8, n_out: int = 4, *,
                 recurrent: bool = True, bias_input: float = 1.0) -> None:
        for name, v in (("n_in", n_in), ("n_hidden", n_hidden), ("n_out", n_out)):
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ValueError(f"{name} must be a positive integer, got {v!r}")
        self.n_in, self.n_hidden, self.n_out = n_in, n_hidden, n_out
        self.recurrent = bool(recurrent)
        self.bias_input = float(bias_input)
        self.n_params = elman_n_params(n_in, n_hidden, n_out, self.recurrent)
        theta = np.array(params, dtype=np.float64).reshape(-1)
        if theta.shape[0] != self.n_params:
            raise ValueError(f"expected {self.n_params} parameters, got {theta.shape[0]}")
        if not np.isfinite(theta).all():
            raise ValueError("parameters must be finite")
        self.params = theta
        self._unpack(theta)
        self._h = np.zeros(n_hidden)
        self._c = np.zeros(n_hidden)
        self._s = np.zeros(n_in)

    def _unpack(self, theta: np.ndarray) -> None:
        ni, nh, no = self.n_in + 1, self.n_hidden, self.n_out
        k = 0

        def take(n: int) -> np.ndarray:
            nonlocal k
            out = theta[k:k + n]
            k += n
            return out

        w_ih = take(ni * nh).reshape(nh, ni)
        w_ho = take(nh * no).reshape(no, nh)
        if self.recurrent:
            w_hc = take(nh)
            w_cc = take(nh)
            w_ch = take(nh * nh).reshape(nh, nh)
            w_bc = take(nh)
        w_bo = take(no)
        take(ni)  # input-unit biases: genome entries without effect (input units are fixed)
        b_h = take(nh)
        b_c = take(nh) if self.recurrent else np.zeros(0)
        b_o = take(no)
        assert k == theta.shape[0]
        b = self.bias_input
        # fold constants and phi's 1/2 into the matrices: phi(x) = tanh(x / 2)
        self._ws = np.ascontiguousarray(0.5 * w_ih[:, : self.n_in])
        self._kh = 0.5 * (w_ih[:, self.n_in] * b + b_h)
        self._who = np.ascontiguousarray(0.5 * w_ho)
        self._ko = 0.5 * (w_bo * b + b_o)
        if self.recurrent:
            self._wch = np.ascontiguousarray(0.5 * w_ch)
            self._whc = 0.5 * w_hc
            self._wcc = 0.5 * w_cc
            self._kc = 0.5 * (w_bc * b + b_c)

    def reset(self) -> None:
        """Zero the hidden, context and output states (start of an evaluation)."""
        self._h[:] = 0.0
        self._c[:] = 0.0

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """One synchronous network step; returns the wheel commands (float32, in (-1, 1))."""
        s = self._s
        s[:] = obs
        if not self.recurrent:
            np.tanh(self._ws @ s + self._kh, out=self._h)
            return np.tanh(self._who @ self._h + self._ko).astype(np.float32)
        h, c = self._h, self._c
        out = np.tanh(self._who @ h + self._ko)
        c_new = np.tanh(self._whc * h + self._wcc * c + self._kc)
        np.tanh(self._ws @ s + self._wch @ c + self._kh, out=h)
        c[:] = c_new
        return out.astype(np.float32)

    def __repr__(self) -> str:
        kind = "Elman" if self.recurrent else "feed-forward"
        return (f"Elman({kind}, {self.n_in}-{self.n_hidden}-{self.n_out}, "
                f"n_params={self.n_params}, bias_input={self.bias_input})")
