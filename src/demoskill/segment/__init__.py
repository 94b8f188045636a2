"""Segmentation of demonstrations into shared skills with the BP-AR-HMM."""

from demoskill.segment.result import (
    ChainSummary,
    DemoSegmentation,
    Segment,
    Segmentation,
    segments_from_labels,
)

__all__ = ["ChainSummary", "DemoSegmentation", "Segment", "Segmentation", "segments_from_labels"]
