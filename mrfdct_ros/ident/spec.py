"""Model specification: which channels, which derivatives, which structure, which solver.

A spec is plain data (loaded from YAML, e.g. the named specs in config/data/model_specs.yaml);
validation errors name the offending key.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from pathlib import Path

import yaml

from mrfdct_ros.ident.errors import IdentificationError

__all__ = ['DEFAULT_TOPIC', 'DerivativeSpec', 'InputSpec', 'LiftedSpec', 'LocalBankSpec',
           'ModelSpec', 'STRUCTURES', 'load_specs']

# Where a channel is read from when neither the spec's `fields` nor the caller name a topic:
# the bench's measurement, channel name = field name.
DEFAULT_TOPIC = '/bench/measurement'

STRUCTURES = ('dmdc', 'lifted', 'local_bank')
DIRECTIONS = ('forward', 'inverse')
SOLVERS = ('svd', 'streaming')
OBSERVABLES = ('tanh', 'direction', 'direction_product', 'abs_rate', 'square')


@dataclass
class InputSpec:
    """One physical input channel and the derivative orders fed to the model."""

    channel: str
    derivatives: list[int] = field(default_factory=lambda: [0, 1, 2])
    unit: str = ''


@dataclass
class DerivativeSpec:
    """Savitzky-Golay settings for derivative estimates."""

    window_s: float = 0.025
    polyorder: int = 3
    causal: bool = False


@dataclass
class LiftedSpec:
    """Nonlinear observables of the inputs (lifted / extended DMDc).

    tanh: tanh(v / scale) per input channel value, the saturating field;
    direction: tanh(dv/dt / rate_scale), the branch of the hysteresis loop;
    direction_product: v * tanh(dv/dt / rate_scale), branch-dependent offset growing with v;
    abs_rate: |dv/dt| (rate-dependent loop width); square: v^2.
    """

    observables: list[str] = field(default_factory=lambda: ['tanh', 'direction',
                                                            'direction_product'])
    scale: dict[str, float] = field(default_factory=dict)       # channel -> value scale
    rate_scale: dict[str, float] = field(default_factory=dict)  # channel -> rate scale


@dataclass
class LocalBankSpec:
    """Local models scheduled by an input channel's level and direction of change."""

    schedule_channel: str = ''
    edges: list[float] = field(default_factory=list)  # level bin edges (empty: one level bin)
    split_direction: bool = True   # separate models for rising and falling schedule channel
    rate_deadband: float = 0.0     # |d/dt| below this counts as rising (keeps runs long)


@dataclass
class ModelSpec:
    """Everything that defines a model's structure and how it is fitted."""

    name: str = 'model'
    gear: int = 1
    direction: str = 'forward'
    states: list[str] = field(default_factory=lambda: ['output_torque_nm'])
    state_units: list[str] = field(default_factory=list)
    inputs: list[InputSpec] = field(default_factory=list)
    structure: str = 'dmdc'
    bias: bool = True
    state_delays: int = 0
    input_delays: int = 0
    dt_s: float = 0.001
    derivative: DerivativeSpec = field(default_factory=DerivativeSpec)
    solver: str = 'streaming'
    rank_omega: int | None = None
    rank_output: int | None = None
    energy_omega: float | None = None
    energy_output: float | None = None
    lifted: LiftedSpec = field(default_factory=LiftedSpec)
    local_bank: LocalBankSpec = field(default_factory=LocalBankSpec)
    allow_unstable: bool = False
    max_gap_factor: float = 3.0
    min_samples_per_regressor: int = 10
    # channel -> "/topic:field.path" for channels that are not fields of DEFAULT_TOPIC
    # (e.g. the scheduler's torque shares on /bench/torque_reference)
    fields: dict[str, str] = field(default_factory=dict)

    def __post_init__(self):
        """Coerce nested dicts (from YAML) and validate."""
        self.inputs = [i if isinstance(i, InputSpec) else _build(InputSpec, i, 'inputs[]')
                       for i in self.inputs]
        for key, cls in (('derivative', DerivativeSpec), ('lifted', LiftedSpec),
                         ('local_bank', LocalBankSpec)):
            value = getattr(self, key)
            if isinstance(value, dict):
                setattr(self, key, _build(cls, value, key))
        self.validate()

    def validate(self) -> None:
        """Raise IdentificationError naming the first invalid setting."""
        def bad(key, why):
            raise IdentificationError(f'model spec {self.name!r}: {key}: {why}')

        if self.direction not in DIRECTIONS:
            bad('direction', f'{self.direction!r} is not one of {DIRECTIONS}')
        if self.structure not in STRUCTURES:
            bad('structure', f'{self.structure!r} is not one of {STRUCTURES}')
        if self.solver not in SOLVERS:
            bad('solver', f'{self.solver!r} is not one of {SOLVERS}')
        if self.gear not in (0, 1, 2):
            bad('gear', f'{self.gear} is not 0, 1 or 2')
        if not self.states:
            bad('states', 'at least one state channel is needed')
        if not self.inputs:
            bad('inputs', 'at least one input channel is needed')
        if self.dt_s <= 0:
            bad('dt_s', f'{self.dt_s} must be positive')
        if self.state_delays < 0 or self.input_delays < 0:
            bad('state_delays/input_delays', 'must be >= 0')
        for spec in self.inputs:
            if not spec.derivatives or any(d not in (0, 1, 2, 3) for d in spec.derivatives):
                bad(f'inputs[{spec.channel}].derivatives', f'{spec.derivatives} not in 0..3')
            if max(spec.derivatives) > self.derivative.polyorder:
                bad('derivative.polyorder',
                    f'{self.derivative.polyorder} < derivative order {max(spec.derivatives)}')
        for observable in self.lifted.observables:
            if observable not in OBSERVABLES:
                bad('lifted.observables', f'{observable!r} is not one of {OBSERVABLES}')
        if self.structure == 'local_bank':
            channels = [i.channel for i in self.inputs]
            if self.local_bank.schedule_channel not in channels:
                bad('local_bank.schedule_channel',
                    f'{self.local_bank.schedule_channel!r} is not an input channel {channels}')
            if sorted(self.local_bank.edges) != list(self.local_bank.edges):
                bad('local_bank.edges', 'must be increasing')
        if len(self.state_units) not in (0, len(self.states)):
            bad('state_units', 'one unit per state channel')
        channels = self.channels
        for channel, path in self.fields.items():
            if channel not in channels:
                bad(f'fields.{channel}', f'not a channel of the spec {channels}')
            topic, sep, field_path = str(path).partition(':')
            if not sep or not topic.strip('/') or not field_path:
                bad(f'fields.{channel}', f'{path!r} is not "/topic:field"')

    @property
    def channels(self) -> list[str]:
        """State channels, then input channels."""
        return list(self.states) + [i.channel for i in self.inputs]

    def field_paths(self) -> dict[str, str]:
        """Channel -> "/topic:field" to read it from.

        The spec's `fields` where it names one, else DEFAULT_TOPIC's field of that name.
        """
        return {c: self.fields.get(c, f'{DEFAULT_TOPIC}:{c}') for c in self.channels}

    @classmethod
    def from_dict(cls, data: dict) -> ModelSpec:
        """Build from a plain dict (e.g. parsed YAML), naming unknown keys."""
        return _build(cls, data, 'model spec')

    def to_dict(self) -> dict:
        """Plain-data form (YAML-ready).

        No `fields` key when it is empty: model files of specs without one read as before.
        """
        data = asdict(self)
        if not data['fields']:
            del data['fields']
        return data


def _build(cls, data, where):
    if not isinstance(data, dict):
        raise IdentificationError(f'{where}: expected a mapping, got {type(data).__name__}')
    known = set(cls.__dataclass_fields__)
    unknown = sorted(set(data) - known)
    if unknown:
        raise IdentificationError(f'{where}: unknown key(s) {unknown}; known: {sorted(known)}')
    return cls(**data)


def load_specs(path: str | Path) -> dict[str, ModelSpec]:
    """Read a YAML file of named specs (top-level key -> spec); errors name file and key."""
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except OSError as exc:
        raise IdentificationError(f'{path}: cannot read ({exc.strerror})') from None
    except yaml.YAMLError as exc:
        raise IdentificationError(f'{path}: not valid YAML ({exc})') from None
    if not isinstance(data, dict):
        raise IdentificationError(f'{path}: expected a mapping of spec names to specs')
    specs = {}
    for name, body in data.items():
        try:
            specs[name] = ModelSpec.from_dict({'name': name, **(body or {})})
        except IdentificationError as exc:
            raise IdentificationError(f'{path}: {name}: {exc}') from None
    return specs
