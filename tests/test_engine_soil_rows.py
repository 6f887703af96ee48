"""The compiled engine and soil rows of the wrong length: the SIMD kernels read a fixed
number of parameters, so a short row must never reach them (a slow test passing the
paper's 8 parameters crashed the process with a segmentation fault after n(s) added two)."""

import numpy as np
import pytest

import tracopt
from tracopt.numeric.engine import evaluate

SOIL = tracopt.soils.get("dry-sand")


def test_paper_rows_of_eight_parameters_mean_no_slip_dependent_exponent():
    full = SOIL.parameter_vector()
    full = np.asarray(full, float)
    assert full.size == len(tracopt.Soil.parameter_names) == 10
    h = np.linspace(0.005, 0.05, 40)
    s = np.linspace(-1.0, 1.0, 40)  # driving and braking kernels
    ten = evaluate("forces", h, s, 0.1, 0.1, np.broadcast_to(full, (40, 10)))
    eight = evaluate("forces", h, s, 0.1, 0.1, np.broadcast_to(full[:8], (40, 8)))
    for a, b in zip(ten, eight):
        np.testing.assert_array_equal(a, b)
    one = evaluate("load", 0.02, 0.3, 0.1, 0.1, full[:8])
    np.testing.assert_array_equal(one, evaluate("load", 0.02, 0.3, 0.1, 0.1, full))


@pytest.mark.parametrize("n", [0, 1, 7, 9, 11])
def test_other_row_lengths_are_refused(n):
    with pytest.raises(ValueError, match="parameters"):
        evaluate("forces", 0.02, 0.3, 0.1, 0.1, np.ones((5, n)))
