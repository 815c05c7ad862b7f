"""The one complex-step derivative: exact to rounding where differences are not."""

import numpy as np

from autobalancer.numerics.complex_step import STEP, jacobian


def test_jacobian_is_exact_to_rounding_at_every_scale():
    def f(x):  # batch (B, 2) -> (B, 3)
        return np.stack([np.sin(x[:, 0]) * x[:, 1], x[:, 0] ** 3, np.exp(x[:, 1] / 7)], axis=1)

    for scale in (1e-9, 1.0, 1e6):  # SI values of the smallest and the largest rotors
        x = np.array([0.3, -2.0]) * scale
        expected = np.array(
            [
                [np.cos(x[0]) * x[1], np.sin(x[0])],
                [3 * x[0] ** 2, 0.0],
                [0.0, np.exp(x[1] / 7) / 7],
            ]
        )
        got = jacobian(f, x)
        assert got.shape == (3, 2)
        np.testing.assert_allclose(got, expected, rtol=1e-14, atol=1e-300)
    # a central difference at its best step is off by ~1e-10 here; the complex step is not
    x = np.array([0.3, -2.0])
    step = np.array([1e-5, 0.0])
    central = (f((x + step)[None]) - f((x - step)[None]))[0] / (2 * step[0])
    assert np.abs(central - jacobian(f, x)[:, 0]).max() > 1e-13
    assert STEP < 1e-20
