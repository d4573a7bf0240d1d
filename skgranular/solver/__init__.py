"""The bundled solver of the scaled depth-averaged equations (Kerswell 2005).

- ``simulate.py``: :func:`simulate_collapse`, :func:`simulate_flow`: grid, checks, output
  times (the controller);
- ``_finite_volume.py``: the scheme, compiled, and its numpy twin (the step);
- ``_limits.py``: the size, step and memory checks;
- ``fluxes.py``: face fluxes the conservative framework shares with the solver, and one
  step of the solver from any profile.
"""

from skgranular.exceptions import DomainTooShortError
from skgranular.solver._limits import peak_memory  # noqa: F401 (the old module's name)
from skgranular.solver.simulate import front_position_exact, simulate_collapse, simulate_flow

__all__ = ["DomainTooShortError", "front_position_exact", "simulate_collapse", "simulate_flow"]
