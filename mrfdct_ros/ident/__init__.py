"""DMDc identification core: solvers, model structures, signals, metrics, model files."""

from mrfdct_ros.ident.dmdc import DmdcResult, GramAccumulator, IllConditionedWarning, exact_dmdc
from mrfdct_ros.ident.errors import IdentificationError
from mrfdct_ros.ident.identify import fit_model, inverse_spec
from mrfdct_ros.ident.metrics import fit_metrics, nrmse_fit_percent
from mrfdct_ros.ident.model import LinearModel, simulate_linear
from mrfdct_ros.ident.signals import Segment, derivative, resample_uniform
from mrfdct_ros.ident.spec import InputSpec, ModelSpec
from mrfdct_ros.ident.store import SegmentStore, StoredSegment

__all__ = [
    'DmdcResult', 'GramAccumulator', 'IdentificationError', 'IllConditionedWarning', 'InputSpec',
    'LinearModel', 'ModelSpec', 'Segment', 'SegmentStore', 'StoredSegment', 'derivative',
    'exact_dmdc', 'fit_metrics', 'fit_model', 'inverse_spec', 'nrmse_fit_percent',
    'resample_uniform', 'simulate_linear',
]
