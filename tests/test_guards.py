"""The guards, each on a step made by hand."""

import numpy as np


def test_round_off_at_the_end_of_the_domain_is_not_material():
    from types import SimpleNamespace

    from skgranular.guards import domain_end

    def step(end_height, last_point=0.9):
        h = np.zeros(10)
        h[-1] = end_height
        return SimpleNamespace(state=SimpleNamespace(x=np.array([last_point])),
                               grid=np.linspace(0.05, 0.95, 10), profiles=(h, 0 * h),
                               initial_max_height=1.0)  # fmt: skip

    assert domain_end(step(9e-16)) is None  # a remap's residue
    assert domain_end(step(1e-9)) == "material reached the end of the domain"
    assert domain_end(step(0.0, last_point=0.96)) is not None
