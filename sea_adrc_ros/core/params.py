"""SEA physical parameters (paper Table 1) with validation."""
from dataclasses import asdict, dataclass, fields, replace
import math
from typing import Mapping

__all__ = ['SeaParameters', 'TABLE_1', 'SEA_FIELDS', 'SEA_UNITS', 'POSITIVE_FIELDS']

POSITIVE_FIELDS = ('I_M', 'I_L', 'k', 'N')
"""The fields that must be > 0 (the others >= 0)."""


@dataclass(frozen=True)
class SeaParameters:
    """
    Physical parameters of a series elastic actuator, eqs 1-2 of Chen, Hu & Gao (2021).

    Motor -> gearbox ``N`` -> torsion spring ``k`` -> load. Angles of the motor are on the
    motor side of the gearbox (``theta_M``), so the spring deflection is ``theta_M/N - theta_L``.

    Parameters
    ----------
    I_M : float > 0
        Motor inertia [kg m^2].
    I_L : float > 0
        Load inertia [kg m^2].
    C_M : float >= 0
        Motor viscous damping [N m s/rad].
    C_L : float >= 0
        Load viscous damping [N m s/rad].
    K_L : float >= 0
        Environment (load-side) stiffness [N m/rad].
    k : float > 0
        Series spring stiffness [N m/rad].
    N : float > 0
        Gear reduction ratio [-].

    Raises
    ------
    ValueError
        If a field is not a finite number, or is out of its range; the message names the field.

    """

    I_M: float = 5.25e-6
    I_L: float = 0.0225
    C_M: float = 4.5356e-6
    C_L: float = 0.4697
    K_L: float = 0.16
    k: float = 0.48
    N: float = 20.0

    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ValueError(f'SEA parameter {f.name} must be a number, got {value!r}')
            if not math.isfinite(value):
                raise ValueError(f'SEA parameter {f.name} must be finite, got {value!r}')
            if f.name in POSITIVE_FIELDS and value <= 0.0:
                raise ValueError(f'SEA parameter {f.name} must be > 0, got {value!r}')
            if value < 0.0:
                raise ValueError(f'SEA parameter {f.name} must be >= 0, got {value!r}')
            object.__setattr__(self, f.name, float(value))

    @classmethod
    def from_mapping(cls, values: Mapping[str, float] | None = None, base=None):
        """
        Build from a mapping of field names, starting from ``base`` (default Table 1).

        Unknown keys are rejected with a ``ValueError`` naming them.
        """
        base = base if base is not None else cls()
        values = dict(values or {})
        unknown = sorted(set(values) - {f.name for f in fields(cls)})
        if unknown:
            raise ValueError(f'unknown SEA parameter(s) {unknown}; '
                             f'known: {[f.name for f in fields(cls)]}')
        return replace(base, **values)

    def replace(self, **changes):
        """Return a copy with some fields changed (validated)."""
        return replace(self, **changes)

    def as_dict(self):
        """Return the parameters as a plain ``dict`` of floats."""
        return asdict(self)

    @property
    def inertia_ratio(self):
        """Load inertia over reflected motor inertia ``I_L/(N^2 I_M)`` [-] (10.71 for Table 1)."""
        return self.I_L / (self.N ** 2 * self.I_M)

    @property
    def damping_ratio(self):
        """Load damping over reflected motor damping ``C_L/(N^2 C_M)`` [-] (258.89, Table 1)."""
        return self.C_L / (self.N ** 2 * self.C_M) if self.C_M > 0 else math.inf


TABLE_1 = SeaParameters()
"""The paper's Table 1 plant (borrowed by the paper from its ref 24)."""


SEA_FIELDS = tuple(f.name for f in fields(SeaParameters))
"""The parameter names in order: ``('I_M', 'I_L', 'C_M', 'C_L', 'K_L', 'k', 'N')``."""

SEA_UNITS = {'I_M': 'kg m^2', 'I_L': 'kg m^2', 'C_M': 'N m s/rad', 'C_L': 'N m s/rad',
             'K_L': 'N m/rad', 'k': 'N m/rad', 'N': '-'}
"""Units of each field, for parameter descriptions."""
