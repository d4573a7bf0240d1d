"""The docstring entries every framework shares, written once.

:func:`framework_docstring` fills the lines ``{shared_parameters}`` (or
``{shared_parameters_absolute_targets}``) and ``{shared_attributes}`` of a framework's
class docstring.
"""

from __future__ import annotations

import textwrap

__all__ = ["SHARED_DOCS", "framework_docstring"]

#: Docstring entries every framework shares, filled in by :func:`framework_docstring`.
SHARED_DOCS = {
    "{shared_parameters}": """\
radius : int or "auto", default=1
    Half-width of the stencil: a site row holds the points ``i - radius`` to
    ``i + radius`` (1 is the paper's three points).  ``"auto"`` lets
    :meth:`collect` choose the smallest radius not below the data's largest
    Courant number ``max(|u| + sqrt(h)) dt / dx`` (``radius_``), so that the
    stencil sees where the material of the next step comes from.
dry_depth : float, default=1e-3
    Sites whose stencil heights are all at most this are dry: left out of
    the collected rows, and kept dry in rollout.  Predicted heights below it
    count as dry too, so that regression noise cannot creep ahead of the
    front.
targets : {"absolute", "increment"}, default="absolute"
    What the regressor learns: the next values themselves, as in the paper,
    or the change of ``h`` and ``u`` over one step (the step adds it back;
    resting material then has increments of exactly zero).  In this
    project's experiments the paper's absolute targets gave the steadier
    rollouts.""",
    "{shared_attributes}": """\
Attributes
----------
n_features_in_ : int
    Number of columns of the site rows seen by :meth:`fit`.
courant_number_ : float
    Largest Courant number ``max(|u| + sqrt(h)) dt / dx`` of the data
    :meth:`collect` last read.
radius_ : int
    The radius ``radius="auto"`` chose (only then).
feature_names_in_ : ndarray of shape (`n_features_in_`,)
    Column names seen by :meth:`fit`, when it got a DataFrame.""",
}
# the shared parameters of a framework whose targets are changes already (the conservative
# framework's face fluxes): only ``targets="absolute"``
SHARED_DOCS["{shared_parameters_absolute_targets}"] = (
    SHARED_DOCS["{shared_parameters}"].split("targets :", 1)[0]
    + """targets : {"absolute"}, default="absolute"
    The only value: a flux is already a change over one step."""
)


def framework_docstring(cls: type) -> type:
    """Class decorator: replace the lines ``{shared_parameters}`` and
    ``{shared_attributes}`` of a framework's docstring by the shared entries (and
    ``{shared_parameters_absolute_targets}`` by the shared parameters of a framework
    that takes ``targets="absolute"`` alone).

    Parameters
    ----------
    cls : type
        A framework class whose docstring holds those lines (each alone on its line).

    Returns
    -------
    type
        ``cls``, its docstring filled in.

    Examples
    --------
    >>> from skgranular.learning.frameworks import framework_docstring
    >>> @framework_docstring
    ... class Mine:
    ...     '''My framework.
    ...
    ...     {shared_attributes}
    ...     '''
    >>> "courant_number_ : float" in Mine.__doc__
    True
    """
    lines = []
    for line in (cls.__doc__ or "").splitlines():
        key = line.strip()
        if key in SHARED_DOCS:
            indent = line[: len(line) - len(line.lstrip())]
            lines.append(textwrap.indent(SHARED_DOCS[key], indent))
        else:
            lines.append(line)
    cls.__doc__ = "\n".join(lines)
    return cls
