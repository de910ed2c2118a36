"""SiamAPN network modules."""

from tracker.models.siamapn import (
    HeadOutputs,
    SiamAPN,
    SiamAPNConfig,
    TemplateFeatures,
    build_siamapn,
)

__all__ = ["HeadOutputs", "SiamAPN", "SiamAPNConfig", "TemplateFeatures", "build_siamapn"]
