"""What a study returns: :class:`Study` and its :class:`Comparison` rows (plain data).

:mod:`lattice_control.paper` re-exports both for the paper's figure groups;
:mod:`lattice_control.literature` extends :class:`Study` with the sources, laws and checks
of the follow-up literature.  The report and the figures read them.
"""

import dataclasses
import math

__all__ = []


@dataclasses.dataclass
class Comparison:
    """One row of the report: an asymptotic formula beside the exact value."""

    quantity: str
    formula: str
    predicted: float
    computed: float
    note: str = ''

    @property
    def relative_difference(self):
        """``(predicted - computed) / computed``."""
        if self.computed == 0:
            return math.inf if self.predicted != 0 else 0.0
        return (self.predicted - self.computed) / abs(self.computed)


@dataclasses.dataclass
class Study:
    """The recomputed data of one figure group of the paper.

    :class:`lattice_control.literature.LiteratureStudy` is one for a follow-up study (its
    source, laws and checks added).

    Attributes
    ----------
    key, title : str
    parameters : dict
        The gains and sizes used.
    series : dict
        Named arrays to plot (see each study's docstring).
    comparisons : list of Comparison
    slopes : dict
        Fitted log-log slopes, name -> (computed, expected).
    notes : list of str
        Explanations, in particular of where an asymptotic formula departs from the exact
        value and why.
    """

    key: str
    title: str
    parameters: dict
    series: dict = dataclasses.field(default_factory=dict)
    comparisons: list = dataclasses.field(default_factory=list)
    slopes: dict = dataclasses.field(default_factory=dict)
    notes: list = dataclasses.field(default_factory=list)

    def __repr__(self):
        return (f"<Study {self.key}: {len(self.series)} series, {len(self.comparisons)} "
                f"comparisons, slopes {', '.join(self.slopes) or 'none'}>")
