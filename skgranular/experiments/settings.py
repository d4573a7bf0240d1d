"""Sizes of one run of the experiments: the paper's, a quick mode's and a toy's."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["ExperimentSettings"]


@dataclass(frozen=True)
class ExperimentSettings:
    """Sizes of one run of the experiments.

    Parameters
    ----------
    dx, dt : float
        The frameworks' spacing and time increment.
    n_centers : int
        RBF centres.
    solver_dx : float
        Cell size of the bundled solver.
    epsilons : tuple of float, default=(3.0, 10.0, 30.0, 100.0)
        The grid searched for the shape parameter.
    alphas : tuple of float, default=(1e-6, 1e-4, 1e-2)
        The grid searched for the ridge term.
    sensitivity_dx : tuple of float, default=(1/10, 1/20, 1/30, 1/50, 1/80)
        ``dx / l0`` of Fig. 5.
    sensitivity_dt : tuple of float, default=(1/100, 1/150, 1/250, 1/400, 1/600)
        ``dt / t_end`` of Fig. 6.
    fixed_dx : float, default=1/50
        ``dx / l0`` held while ``dt`` varies (the paper's).
    fixed_dt : float, default=1/400
        ``dt / t_end`` held while ``dx`` varies (the paper's).

    Examples
    --------
    >>> from skgranular.experiments import ExperimentSettings
    >>> s = ExperimentSettings.paper()
    >>> s.dx, s.dt, s.n_centers
    (0.01, 0.005, 10000)
    """

    dx: float
    dt: float
    n_centers: int
    solver_dx: float
    epsilons: tuple = (3.0, 10.0, 30.0, 100.0)
    alphas: tuple = (1e-6, 1e-4, 1e-2)
    sensitivity_dx: tuple = (1 / 10, 1 / 20, 1 / 30, 1 / 50, 1 / 80)
    sensitivity_dt: tuple = (1 / 100, 1 / 150, 1 / 250, 1 / 400, 1 / 600)
    fixed_dx: float = 1 / 50
    fixed_dt: float = 1 / 400

    @classmethod
    def tiny(cls) -> ExperimentSettings:
        """Toy sizes for a smoke run in seconds (the doctests); not for conclusions.

        Returns
        -------
        ExperimentSettings

        Examples
        --------
        >>> from skgranular.experiments import ExperimentSettings
        >>> ExperimentSettings.tiny().n_centers
        300
        """
        grid = {"epsilons": (30.0,), "alphas": (1e-2,)}
        sweeps = {"sensitivity_dx": (1 / 5,), "sensitivity_dt": (1 / 50,)}
        fixed = {"fixed_dx": 1 / 5, "fixed_dt": 1 / 50}
        return cls(dx=0.04, dt=0.02, n_centers=300, solver_dx=0.02, **grid, **sweeps, **fixed)

    @classmethod
    def paper(cls) -> ExperimentSettings:
        """The paper's sizes: dx = 0.01, dt = 0.005, 1e4 centres.

        Returns
        -------
        ExperimentSettings
        """
        return cls(dx=0.01, dt=0.005, n_centers=10_000, solver_dx=0.005)

    @classmethod
    def quick(cls) -> ExperimentSettings:
        """Coarse grids and 1500 centres (the default of :func:`reproduce`).

        Returns
        -------
        ExperimentSettings

        Examples
        --------
        >>> from skgranular.experiments import ExperimentSettings
        >>> s = ExperimentSettings.quick()
        >>> s.dx, s.n_centers
        (0.02, 1500)
        """
        return cls(
            dx=0.02,
            dt=0.01,
            n_centers=1500,
            solver_dx=0.01,
            epsilons=(10.0, 30.0, 100.0),
            alphas=(1e-4, 1e-2),
            sensitivity_dx=(1 / 10, 1 / 15, 1 / 20),
            sensitivity_dt=(1 / 100, 1 / 200, 1 / 400),
            fixed_dx=1 / 15,
            fixed_dt=1 / 200,
        )
