"""
The configuration a controller is designed from: :class:`ControllerConfig`.

Its fields, defaults and ranges are those of the one parameter table,
:data:`~sea_adrc_ros.core.settings.CONTROLLER_SETTINGS`: every default comes from there
(:func:`~sea_adrc_ros.core.settings.config_default`), and :meth:`ControllerConfig.validate`
checks the table's ranges and the Nyquist rule.
"""
from dataclasses import dataclass, field, fields, replace
import math

from .design import DesignError
from .params import SeaParameters
from .profiles import Profile, profile_from_spec
from .settings import (ALL_VARIANTS, config_default, CONTROLLER_SETTINGS, PAPER_BANDWIDTHS,
                       SettingError, VARIANTS)

__all__ = ['ControllerConfig', 'excitation_profile']


@dataclass(frozen=True)
class ControllerConfig:
    """
    Everything a controller is designed from. All bandwidths in rad/s.

    Every field's default is the table's, in force mode
    (:data:`~sea_adrc_ros.core.settings.CONTROLLER_SETTINGS`); :meth:`default` gives another
    mode's.

    Parameters
    ----------
    mode : {'force', 'position'}
    variant : str
        One of ``VARIANTS[mode]``, or ``'open_loop'`` (the setpoint is the motor torque).
    rate : float > 0
        Control rate [Hz]; the period is ``1/rate``.
    observer_bandwidth : float > 0
        ESO bandwidth ``omega_o``: all observer poles at ``exp(-omega_o/rate)``.
    control_bandwidth : float > 0
        ``omega_c``: the closed-loop poles of the nominal loop.
    feedforward_cutoff : float > 0
        Butterworth cutoff of ``P_F`` (eq 46), force mode.
    q_filter_cutoff : float > 0
        DOB Q-filter cutoff (force ``dob``).
    tdc_inertia : float > 0
        Time-delay control's inertia ``Mbar`` [kg m^2] (force ``tdc``; default Table 1's
        ``I_M``, independent of ``model``: TDC uses no model of the motor).
    torque_limit : float > 0
        Motor torque saturation [N m] (``inf`` for none).
    torque_rate_limit : float > 0
        Largest torque change [N m/s] (``inf`` for none).
    eso_form : {'current', 'predictor'}
        Discrete ESO form (see :mod:`~sea_adrc_ros.core.observers`).
    torque_excitation : str or profile spec
        A profile [N m] added to the law's torque before the limits (YAML/JSON text or a
        spec for :func:`~sea_adrc_ros.core.profiles.profile_from_spec`; ``''``: none), on the
        controller's own time ``steps * dt`` since its reset or engage: identification in
        closed loop (docs/identification.md).
    model : SeaParameters
        The controller's model of the plant (separate from the plant: mismatch is a change
        here).

    """

    mode: str = config_default('mode')
    variant: str = config_default('variant')
    rate: float = config_default('rate')
    observer_bandwidth: float = config_default('observer_bandwidth')
    control_bandwidth: float = config_default('control_bandwidth')
    feedforward_cutoff: float = config_default('feedforward_cutoff')
    q_filter_cutoff: float = config_default('q_filter_cutoff')
    tdc_inertia: float = config_default('tdc_inertia')
    torque_limit: float = config_default('torque_limit')
    torque_rate_limit: float = config_default('torque_rate_limit')
    eso_form: str = config_default('eso_form')
    torque_excitation: object = config_default('torque_excitation')
    model: SeaParameters = field(default_factory=SeaParameters)

    @classmethod
    def default(cls, mode='force', **changes):
        """Return the paper's defaults for ``mode`` (§5 bandwidths), with ``changes`` applied."""
        if mode not in VARIANTS:
            raise DesignError(f'mode must be one of {sorted(VARIANTS)}, got {mode!r}')
        base = dict(mode=mode, variant=VARIANTS[mode][0], **PAPER_BANDWIDTHS[mode])
        base.update(changes)
        return cls(**base)

    def as_settings(self) -> dict:
        """
        Return the configuration as ``{parameter name: value}`` of the one table.

        The model fields are ``model.I_M`` ...; this is what a node publishes and a bag keeps
        (``controller/configuration``), and :meth:`from_settings` reads it back.
        """
        out = {}
        for s in CONTROLLER_SETTINGS:
            if s.field.startswith('model.'):
                out[s.name] = getattr(self.model, s.field[len('model.'):])
            else:
                out[s.name] = getattr(self, s.field)
        return out

    @classmethod
    def from_settings(cls, values: dict) -> 'ControllerConfig':
        """Build from :meth:`as_settings`' mapping; unknown names raise ``DesignError``."""
        by_name = {s.name: s for s in CONTROLLER_SETTINGS}
        unknown = sorted(set(values) - set(by_name))
        if unknown:
            raise DesignError(f'unknown controller setting(s) {unknown}')
        model = {s.field[len('model.'):]: values[s.name] for s in CONTROLLER_SETTINGS
                 if s.field.startswith('model.') and s.name in values}
        fields_ = {by_name[n].field: v for n, v in values.items()
                   if not by_name[n].field.startswith('model.')}
        return cls.default(fields_.pop('mode', 'force'), model=SeaParameters.from_mapping(model),
                           **fields_)

    def replace(self, **changes):
        """Return a copy with ``changes`` (field names) applied; not validated until designed."""
        unknown = set(changes) - {f.name for f in fields(self)}
        if unknown:
            raise DesignError(f'unknown controller setting(s) {sorted(unknown)}')
        return replace(self, **changes)

    @property
    def dt(self):
        """Control period [s]."""
        return 1.0 / self.rate

    def validate(self):
        """
        Raise :class:`DesignError` naming the first invalid setting.

        The ranges are those of :data:`~sea_adrc_ros.core.settings.CONTROLLER_SETTINGS`; the
        bandwidths the variant uses must also be below the Nyquist frequency ``pi * rate``.
        """
        if self.mode not in VARIANTS:
            raise DesignError(f'mode must be one of {sorted(VARIANTS)}, got {self.mode!r}')
        if self.variant not in ALL_VARIANTS[self.mode]:
            raise DesignError(f'controller {self.variant!r} is not a {self.mode} controller; '
                              f'choose one of {list(VARIANTS[self.mode])}')
        if not isinstance(self.model, SeaParameters):
            raise DesignError('model must be SeaParameters')
        excitation_profile(self.torque_excitation)      # DesignError if it is no profile
        table = [s for s in CONTROLLER_SETTINGS if not s.field.startswith('model.')]
        for setting in table:
            try:
                setting.check(getattr(self, setting.field), self.mode)
            except SettingError as error:
                raise DesignError(str(error)) from None
        nyquist = math.pi * self.rate
        for setting in table:
            value = getattr(self, setting.field)
            if setting.below_nyquist and setting.applies(self.mode, self.variant) \
                    and value >= nyquist:
                raise DesignError(f'{setting.field} {value:g} rad/s is at or beyond the '
                                  f'Nyquist frequency {nyquist:.1f} rad/s of the '
                                  f'{self.rate:g} Hz rate')


def excitation_profile(spec):
    """
    Return the torque excitation profile of a ``torque_excitation`` value (None for none).

    Parameters
    ----------
    spec : str, number, mapping, list or Profile
        YAML/JSON text (``''`` or ``'none'``: none) or a profile spec [N m].

    Raises
    ------
    DesignError
        If it is not valid YAML or not a profile (the message names ``torque_excitation``).

    """
    import yaml                                   # only parsed once, at design time

    if spec is None or (isinstance(spec, str) and spec.strip().lower() in ('', 'none')):
        return None
    try:
        value = yaml.safe_load(spec) if isinstance(spec, str) else spec
        return value if isinstance(value, Profile) else profile_from_spec(value)
    except (yaml.YAMLError, TypeError, ValueError) as error:
        raise DesignError(f'torque_excitation: {str(error).splitlines()[0]}') from None
