"""The linear part in python-control: sympy coefficients vs python-control's own ss2tf."""
from __future__ import annotations

import control
import numpy as np
import pytest

from castor_tsypkin.castor import control_coefficients, linear_part, paper_case

# Tolerance for sympy (exact algebra, then one double-precision evaluation) against
# python-control's ss2tf (scipy: characteristic polynomial from the eigenvalues of A and the
# numerator from those of A - B C, i.e. an eigen/polynomial computation).  A backward-stable
# eigensolver gives errors of order eps * ||A|| in the roots; the coefficient of p^(N-j) of a
# degree-N monic polynomial then errs by about eps * rho^j, rho being the spectral radius of
# A (~1e2 here), and a numerator coefficient by eps * |C| |B| rho^j.  Coefficients that
# vanish exactly (odd powers in the denominator, the alpha = 0 constant term) only carry that
# absolute error, so we allow rel 1e-9 plus an absolute 1e-9 * gain * rho^j: several orders
# above the eigen route's error (measured: at most 2e-15 in those units over all 25 cases), and still far below
# the effect of changing any parameter in its last printed digit.
RTOL = 1e-9


def _compare(ours, theirs, rho, gain):
    ours = np.asarray(ours, float)
    theirs = np.asarray(theirs, float)
    n = max(len(ours), len(theirs))
    ours = np.concatenate([np.zeros(n - len(ours)), ours])  # ss2tf may keep leading zeros
    theirs = np.concatenate([np.zeros(n - len(theirs)), theirs])
    # entry j (highest power first) is the coefficient of p^(n-1-j): natural size rho^j
    scale = gain * np.maximum(rho, 1.0) ** np.arange(n)
    err = np.abs(ours - theirs)
    assert np.all(err <= RTOL * np.abs(theirs) + RTOL * scale), (ours, theirs, err)


@pytest.mark.parametrize("n", range(1, 26))
@pytest.mark.parametrize("which", ["G", "GH"])
def test_sympy_against_ss2tf(n, which):
    params = paper_case(n)
    tf = params.GH_tf() if which == "GH" else params.G_tf()
    ours_num = np.atleast_1d(np.squeeze(tf.num[0][0]))
    ours_den = np.atleast_1d(np.squeeze(tf.den[0][0]))
    num, den = control_coefficients(params, which)
    rho = max(abs(np.linalg.eigvals(params.A)))
    C = params.q if which == "GH" else np.array([1.0, 0, 0, 0])
    gain = np.linalg.norm(C) * np.linalg.norm(params.u)
    _compare(ours_den, den, rho, 1.0)
    _compare(ours_num, num, rho, gain)


@pytest.mark.parametrize("n", [1, 3, 5, 14, 15, 20])
def test_frequency_response_three_ways(n):
    """GH(i w) from sympy's tf, from control's StateSpace and from a direct linear solve.

    At w away from the undamped poles the three differ only by rounding in a 4x4 solve
    and a polynomial evaluation; rel 1e-9.
    """
    params = paper_case(n)
    lp = linear_part(params)
    for w in (3.0, 37.0, 250.0):
        s = 1j * w
        direct = params.q @ np.linalg.solve(s * np.eye(4) - params.A, params.u)
        assert complex(lp.GH(s)) == pytest.approx(direct, rel=1e-9)
        assert complex(lp.ss(s)) == pytest.approx(direct, rel=1e-9)
        theta = np.linalg.solve(s * np.eye(4) - params.A, params.u)[0]
        assert complex(lp.G(s)) == pytest.approx(theta, rel=1e-9)


def test_types_and_signals():
    params = paper_case(5)
    ss = params.state_space()
    assert isinstance(ss, control.StateSpace)
    assert ss.ninputs == 1 and ss.noutputs == 1 and ss.nstates == 4
    assert ss.input_labels == ["w"] and ss.output_labels == ["sigma"]
    assert isinstance(params.G_tf(), control.TransferFunction)
    assert isinstance(params.GH_tf(), control.TransferFunction)


@pytest.mark.parametrize("n", range(1, 26))
def test_high_frequency_gain_is_qTu(n):
    """lim p GH(p) = q^T u (eq. 35): GH's numerator leads with q^T u, den is monic."""
    params = paper_case(n)
    num = np.atleast_1d(np.squeeze(params.GH_tf().num[0][0]))
    den = np.atleast_1d(np.squeeze(params.GH_tf().den[0][0]))
    assert den[0] == 1.0
    assert num[0] == pytest.approx(params.qTu, rel=1e-12)  # same expression, two codings


def test_relay_system_tf_agrees():
    """The generic RelaySystem's own tf (ss2tf) agrees with the sympy GH (tolerance above)."""
    params = paper_case(5)
    rs_tf = params.relay_system().tf
    num = np.atleast_1d(np.squeeze(rs_tf.num[0][0]))
    den = np.atleast_1d(np.squeeze(rs_tf.den[0][0]))
    rho = max(abs(np.linalg.eigvals(params.A)))
    _compare(np.squeeze(params.GH_tf().den[0][0]), den / den[0], rho, 1.0)
    gain = np.linalg.norm(params.q) * np.linalg.norm(params.u)
    _compare(np.squeeze(params.GH_tf().num[0][0]), num / den[0], rho, gain)


def test_control_coefficients_rejects_unknown_output():
    with pytest.raises(ValueError, match="output must be"):
        control_coefficients(paper_case(5), "H")


def test_tolerance_detects_a_last_digit_change():
    """The comparison above is not vacuous: changing I_wo in its last printed digit
    (0.540 -> 0.541) moves the coefficients well outside the tolerance."""
    params = paper_case(5)
    other = params.replace(I_wo=0.541)
    rho = max(abs(np.linalg.eigvals(params.A)))
    num, den = control_coefficients(other, "GH")
    with pytest.raises(AssertionError):
        _compare(np.squeeze(params.GH_tf().den[0][0]), den, rho, 1.0)
