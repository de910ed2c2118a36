"""Tracker backend sections: SiamAPN with trained weights, or the sim-only oracle."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal

from pydantic import Field, model_validator

from follow.config._base import Section

__all__ = [
    "NanoTrackTrackerConfig",
    "OracleTrackerConfig",
    "SiamAPNTrackerConfig",
    "TrackerBackendConfig",
]


class SiamAPNTrackerConfig(Section):
    """SiamAPN inference on the newest frame."""

    type: Literal["siamapn"] = Field(default="siamapn", description="Backend kind: SiamAPN.")
    weights: Path | None = Field(
        default=None,
        description="Checkpoint file (ours or the official state_dict); relative: against "
        "the config file's folder. Unset: the shipped checkpoint (tracker.weights); "
        "'random' gives untrained weights that track nothing.",
    )
    device: str = Field(
        default="cpu", min_length=1, description="torch device, e.g. 'cpu', 'cuda:0'."
    )
    runtime: Literal["torch", "onnxruntime"] = Field(
        default="torch",
        description="Inference runtime: torch, or ONNX Runtime on the graphs of `follow "
        "export onnx` in onnx_dir (fp32, CPU; pip install '.[onnx]').",
    )
    onnx_dir: Path | None = Field(
        default=None,
        description="Folder of siamapn_template.onnx and siamapn_search.onnx (runtime "
        "onnxruntime); relative: against the config file's folder.",
    )
    precision: Literal["fp32", "fp16", "bf16", "auto"] = Field(
        default="fp32",
        description="Inference precision: fp32 (exact), bf16 (CPUs with native bf16, or CUDA), "
        "fp16 (CUDA), auto (fp16 on CUDA, bf16 on a CPU with native bf16, else fp32).",
    )
    packed_graph: bool = Field(
        default=True,
        description="bf16 on a CPU: run the search branch as prepacked oneDNN convolutions "
        "with fused ReLUs (the same network, faster; float32 GroupNorms); false: the plain "
        "module graph.",
    )
    lost_score: float | None = Field(
        default=None,
        ge=0.0,
        le=1.0,
        description="A best score below this is a low frame; null: the value calibrated "
        "with the weights (follow.tracking.backends.lost_score_of).",
    )
    lost_after_frames: int = Field(
        default=3,
        ge=1,
        le=60,
        description="The target is lost after this many consecutive low frames; the low "
        "frames in between are not used for the estimate.",
    )
    penalty_k: float | None = Field(
        default=None,
        ge=0.0,
        le=1.0,
        description="Scale-change penalty; null: the value tuned with the weights.",
    )
    window_influence: float | None = Field(
        default=None,
        ge=0.0,
        le=1.0,
        description="Cosine window weight; null: the value tuned with the weights.",
    )
    size_lr: float | None = Field(
        default=None,
        ge=0.0,
        le=1.0,
        description="Box size smoothing rate; null: the value tuned with the weights.",
    )

    @model_validator(mode="after")
    def _runtime_files(self) -> SiamAPNTrackerConfig:
        if self.runtime == "onnxruntime" and self.onnx_dir is None:
            raise ValueError("onnx_dir: runtime onnxruntime needs the exported graphs' folder")
        return self


class NanoTrackTrackerConfig(Section):
    """NanoTrack v2 through OpenCV's TrackerNano, to compare with SiamAPN in the loop."""

    type: Literal["nanotrack"] = Field(
        default="nanotrack", description="Backend kind: NanoTrack v2 (OpenCV TrackerNano)."
    )
    backbone_onnx: Path = Field(
        description="NanoTrack v2 backbone graph (nanotrack_backbone_sim.onnx); relative: "
        "against the config file's folder."
    )
    head_onnx: Path = Field(
        description="NanoTrack v2 neck and head graph (nanotrack_head_sim.onnx); relative: "
        "against the config file's folder."
    )
    lost_score: float = Field(
        default=0.3, ge=0.0, le=1.0, description="A score below this is reported lost."
    )


class OracleTrackerConfig(Section):
    """The sim's ground-truth box with noise, latency and dropouts (sim source only)."""

    type: Literal["oracle"] = Field(
        default="oracle", description="Backend kind: ground-truth oracle."
    )
    noise_px_std: float = Field(
        default=1.0,
        ge=0.0,
        le=50.0,
        description="Noise std-dev on box centre and size (px).",
    )
    latency_s: float = Field(
        default=0.03,
        ge=0.0,
        le=2.0,
        description="Delay (s) before a result is returned, as inference.",
    )
    dropout_prob: float = Field(
        default=0.0, ge=0.0, le=1.0, description="Chance per frame that a dropout burst starts."
    )
    dropout_duration_s: float = Field(
        default=0.3,
        ge=0.0,
        le=30.0,
        description="Length (s) of each dropout burst (reported lost).",
    )
    min_visible_fraction: float = Field(
        default=0.3, ge=0.0, le=1.0, description="Below this visible fraction the target is lost."
    )
    score: float = Field(default=0.9, ge=0.0, le=1.0, description="Score reported while visible.")
    seed: int = Field(default=0, ge=0, description="Random seed of the noise and dropouts.")


TrackerBackendConfig = Annotated[
    SiamAPNTrackerConfig | NanoTrackTrackerConfig | OracleTrackerConfig,
    Field(discriminator="type"),
]
