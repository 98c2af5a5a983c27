"""Elman controller: parameter count, layout and synchronous-update semantics by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gesp_evo.controllers.elman import Elman, elman_n_params


def phi(x: float) -> float:
    return 2.0 / (1.0 + math.exp(-x)) - 1.0


# documented layout of the default 2-8-4 network (weights, then biases)
W_IH, W_HO, W_HC, W_CC, W_CH, W_BC, W_BO = 0, 24, 56, 64, 72, 136, 144
B_IN, B_H, B_C, B_O = 148, 151, 159, 167


def test_parameter_count():
    assert elman_n_params() == 171
    assert Elman(np.zeros(171)).n_params == 171
    assert elman_n_params(recurrent=False) == 24 + 32 + 4 + 3 + 8 + 4
    with pytest.raises(ValueError, match="expected 171"):
        Elman(np.zeros(170))
    with pytest.raises(ValueError, match="finite"):
        Elman(np.full(171, np.nan))


def test_phi_is_tanh_half():
    net = Elman(np.zeros(171))
    theta = np.zeros(171)
    theta[B_O] = 0.7
    out = Elman(theta)(np.zeros(2))
    assert out[0] == pytest.approx(phi(0.7), abs=1e-7) == pytest.approx(math.tanh(0.35))
    assert net(np.zeros(2)).dtype == np.float32


def hand_net() -> np.ndarray:
    theta = np.zeros(171)
    theta[W_IH + 0 * 3 + 0] = 2.0       # sensor 0 -> hidden 0
    theta[W_HO + 1 * 8 + 0] = 4.0       # hidden 0 -> output 1
    theta[W_HC + 0] = 1.0               # hidden 0 -> context 0
    theta[W_CC + 0] = 0.5               # context 0 self-loop
    theta[W_CH + 2 * 8 + 0] = 3.0       # context 0 -> hidden 2
    theta[W_HO + 2 * 8 + 2] = 1.0       # hidden 2 -> output 2
    theta[W_BO + 3] = 1.0               # bias input -> output 3
    theta[B_O + 3] = 0.5                # output 3 bias
    theta[B_IN:B_IN + 3] = 100.0        # input-unit biases: no effect
    return theta


def test_synchronous_update_by_hand():
    """A pulse on sensor 0 at t=1 reaches output 1 at t=2 (one layer per step) and, through the
    context unit, output 2 at t=4; the bias path gives output 3 from the first step."""
    net = Elman(hand_net())
    pulse = [np.array([1.0, 0.0])] + [np.zeros(2)] * 4
    outs = [net(s).astype(float) for s in pulse]
    c2 = phi(phi(2.0))               # context 0 at t=2: phi(1 * h1[0] + 0.5 * c1[0])
    want = [
        [0, 0, 0, phi(1.5)],                          # t=1: only the bias path
        [0, phi(4 * phi(2.0)), 0, phi(1.5)],          # t=2: h1[0] = phi(2) reaches output 1
        [0, 0, 0, phi(1.5)],                          # t=3: h2 = phi(W_ch c1) = 0
        [0, 0, phi(phi(3 * c2)), phi(1.5)],           # t=4: h3[2] = phi(3 c2) reaches output 2
        [0, 0, phi(phi(3 * phi(0.5 * c2))), phi(1.5)],  # t=5: c3 = phi(0.5 c2)
    ]
    for t, (o, w) in enumerate(zip(outs, want, strict=True), start=1):
        np.testing.assert_allclose(o, w, atol=1e-6, err_msg=f"step {t}")
    net.reset()
    np.testing.assert_allclose(net(pulse[0]), want[0], atol=1e-6)


def test_bias_input_ablation():
    net = Elman(hand_net(), bias_input=0.0)
    np.testing.assert_allclose(net(np.zeros(2)), [0, 0, 0, phi(0.5)], atol=1e-6)


def test_params_are_copied_and_unclipped():
    theta = np.zeros(171)
    theta[B_O] = 5.0
    net = Elman(theta)
    theta[B_O] = -5.0
    assert net(np.zeros(2))[0] == pytest.approx(phi(5.0), abs=1e-6)


def test_feed_forward_propagates_within_step():
    n = elman_n_params(recurrent=False)
    theta = np.zeros(n)
    theta[0] = 2.0                 # sensor 0 -> hidden 0
    theta[24 + 1 * 8 + 0] = 4.0    # hidden 0 -> output 1
    net = Elman(theta, recurrent=False)
    np.testing.assert_allclose(net(np.array([1.0, 0.0])), [0, phi(4 * phi(2.0)), 0, 0],
                               atol=1e-6)
    np.testing.assert_allclose(net(np.zeros(2)), [0, 0, 0, 0], atol=1e-7)


def test_other_sizes():
    net = Elman(np.zeros(elman_n_params(3, 5, 2)), 3, 5, 2)
    assert net(np.zeros(3)).shape == (2,)
