"""Segmentation of demonstrations into shared skills with the BP-AR-HMM."""

from demoskill.segment.ardata import ARData, make_ar_data
from demoskill.segment.estimator import BPARHMM, labels_from_modes
from demoskill.segment.mniw import MNIWPrior, SufficientStats
from demoskill.segment.result import (
    ChainSummary,
    DemoSegmentation,
    Segment,
    Segmentation,
    segments_from_labels,
)
from demoskill.segment.sampler import (
    MOVES,
    ChainResult,
    ChainState,
    SamplerSettings,
    init_state,
    log_likelihood,
    run_chain,
    sweep,
)

__all__ = [
    "BPARHMM",
    "MOVES",
    "ARData",
    "ChainResult",
    "ChainState",
    "ChainSummary",
    "DemoSegmentation",
    "MNIWPrior",
    "SamplerSettings",
    "Segment",
    "Segmentation",
    "SufficientStats",
    "init_state",
    "labels_from_modes",
    "log_likelihood",
    "make_ar_data",
    "run_chain",
    "segments_from_labels",
    "sweep",
]
