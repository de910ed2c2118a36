"""SiamAPN as two ONNX graphs, and the tracker running them under ONNX Runtime.

``export_onnx`` writes ``siamapn_template.onnx`` (exemplar ``z`` 1x3x127x127 BGR 0..255 to
the APN and head template kernels) and ``siamapn_search.onnx`` (search ``x``, 1x3x255x255
for the mobile models and 1x3x287x287 for AlexNet, and the two kernels to cls1, cls2,
cls3, loc and the APN shape map), plus ``siamapn_onnx.json`` (names, shapes, opset, the
weights' SHA-256, the architecture and the tracker constants tuned with the weights). The
template branch runs once per target, the search graph once per frame: the same split as
the torch path.

``OnnxInferenceModel`` stands in for ``tracker.inference.InferenceModel`` inside
:class:`tracker.SiamAPNTracker`, so crops, post-processing and the lost logic are the
same code whatever the runtime. ONNX Runtime is an optional extra (``pip install
".[onnx]"``); exporting needs the ``onnx`` package too.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

import torch
from torch import nn

from tracker.errors import TrackerError
from tracker.models import HeadOutputs, SiamAPN, SiamAPNConfig, TemplateFeatures

__all__ = [
    "OnnxInferenceModel",
    "OnnxSiamAPN",
    "export_onnx",
    "onnx_inference_defaults",
    "onnx_model_config",
]

TEMPLATE_ONNX = "siamapn_template.onnx"
SEARCH_ONNX = "siamapn_search.onnx"
META_JSON = "siamapn_onnx.json"
_OPSET = 17


class _Template(nn.Module):
    def __init__(self, model: SiamAPN) -> None:
        super().__init__()
        self.model = model

    def forward(self, z: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        t = self.model.template(z)
        return t.apn_kernel, t.head_kernel


class _Search(nn.Module):
    def __init__(self, model: SiamAPN) -> None:
        super().__init__()
        self.model = model

    def forward(
        self, x: torch.Tensor, apn_kernel: torch.Tensor, head_kernel: torch.Tensor
    ) -> tuple[torch.Tensor, ...]:
        empty = apn_kernel.new_zeros(0)  # z4/z5 are not used by the search step
        o = self.model.track(x, TemplateFeatures(empty, empty, apn_kernel, head_kernel))
        return o.cls1, o.cls2, o.cls3, o.loc, o.shape


def export_onnx(model: SiamAPN, out_dir: Path, weights_sha256: str | None = None) -> list[Path]:
    """Write the template and search graphs (fp32) and their description to ``out_dir``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    net = model.float().eval()  # the wrappers below are exported in eval mode and left there,
    arch = model.config  # so the caller's network stays in eval mode with its statistics
    ez, ex = arch.exemplar_size_px, arch.instance_size_px
    z = torch.rand(1, 3, ez, ez) * 255
    x = torch.rand(1, 3, ex, ex) * 255
    template, search = _Template(net).eval(), _Search(net).eval()
    with torch.no_grad():
        apn_kernel, head_kernel = template(z)
    kernels = ["apn_kernel", "head_kernel"]
    outputs = ["cls1", "cls2", "cls3", "loc", "shape"]
    torch.onnx.export(
        template, (z,), str(out_dir / TEMPLATE_ONNX),
        input_names=["z"], output_names=kernels, opset_version=_OPSET, dynamo=False,
    )  # fmt: skip
    torch.onnx.export(
        search, (x, apn_kernel, head_kernel), str(out_dir / SEARCH_ONNX),
        input_names=["x", *kernels], output_names=outputs, opset_version=_OPSET, dynamo=False,
    )  # fmt: skip
    meta = {
        "format": "siamfollow-siamapn-onnx",
        "opset": _OPSET,
        "template": {"file": TEMPLATE_ONNX, "inputs": {"z": [1, 3, ez, ez]}, "outputs": kernels},
        "search": {
            "file": SEARCH_ONNX,
            "inputs": {"x": [1, 3, ex, ex], **{k: "from the template graph" for k in kernels}},
            "outputs": outputs,
        },
        "pixels": "BGR 0..255, float32, NCHW",
        "weights_sha256": weights_sha256,
        "model_config": arch.to_dict(),
        "inference": dict(model.inference_defaults),
    }
    (out_dir / META_JSON).write_text(json.dumps(meta, indent=1) + "\n")
    return [out_dir / TEMPLATE_ONNX, out_dir / SEARCH_ONNX, out_dir / META_JSON]


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _read_meta(onnx_dir: Path) -> dict[str, Any]:
    path = Path(onnx_dir) / META_JSON
    if not path.is_file():
        raise TrackerError(f"{path}: not found (make it with: follow export onnx)")
    try:
        meta = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise TrackerError(f"{path}: unreadable ({exc})") from exc
    if not isinstance(meta, dict):
        raise TrackerError(f"{path}: not a siamfollow ONNX description")
    return meta


def onnx_model_config(onnx_dir: Path) -> SiamAPNConfig:
    """The architecture the graphs of ``onnx_dir`` were exported from (the official one
    for graphs whose description predates the field)."""
    data = _read_meta(onnx_dir).get("model_config") or {}
    try:
        return SiamAPNConfig.from_dict(dict(data))
    except (TypeError, ValueError) as exc:
        raise TrackerError(f"{onnx_dir}: bad model_config in {META_JSON}: {exc}") from exc


def onnx_inference_defaults(onnx_dir: Path) -> dict[str, Any]:
    """The tracker constants tuned with the weights the graphs were exported from."""
    data = _read_meta(onnx_dir).get("inference") or {}
    return dict(data) if isinstance(data, dict) else {}


class OnnxSiamAPN:
    """The two graphs under ONNX Runtime, with ``SiamAPN.template`` / ``track``'s interface."""

    def __init__(self, onnx_dir: Path, threads: int = 2) -> None:
        try:
            import onnxruntime as ort
        except ImportError as exc:
            raise TrackerError(
                'tracker.runtime onnxruntime needs ONNX Runtime: pip install ".[onnx]"'
            ) from exc
        paths = [Path(onnx_dir) / TEMPLATE_ONNX, Path(onnx_dir) / SEARCH_ONNX]
        for path in paths:
            if not path.is_file():
                raise TrackerError(f"{path}: not found (make it with: follow export onnx)")
        options = ort.SessionOptions()
        options.intra_op_num_threads = threads
        providers = ["CPUExecutionProvider"]
        self._template = ort.InferenceSession(str(paths[0]), options, providers=providers)
        self._search = ort.InferenceSession(str(paths[1]), options, providers=providers)
        self._search_inputs = [i.name for i in self._search.get_inputs()]

    def template(self, z: torch.Tensor) -> TemplateFeatures:
        """The kernels of exemplar ``z`` (the backbone maps are not kept)."""
        apn, head = self._template.run(None, {"z": z.detach().float().cpu().numpy()})
        empty = torch.zeros(0)
        return TemplateFeatures(empty, empty, torch.from_numpy(apn), torch.from_numpy(head))

    def track(self, x: torch.Tensor, template: TemplateFeatures) -> HeadOutputs:
        """Head outputs for search crop ``x`` against ``template``."""
        feeds: dict[str, Any] = {
            "x": x.detach().float().cpu().numpy(),
            "apn_kernel": template.apn_kernel.numpy(),
            "head_kernel": template.head_kernel.numpy(),
        }
        out = self._search.run(None, {k: feeds[k] for k in self._search_inputs})
        cls1, cls2, cls3, loc, shape = (torch.from_numpy(a) for a in out)
        return HeadOutputs(cls1=cls1, cls2=cls2, cls3=cls3, loc=loc, shape=shape)


class OnnxInferenceModel:
    """``tracker.inference.InferenceModel``'s interface over :class:`OnnxSiamAPN` (fp32, CPU)."""

    precision = "fp32"
    device = torch.device("cpu")
    dtype = torch.float32

    def __init__(self, onnx_dir: Path, threads: int = 2) -> None:
        self.net = OnnxSiamAPN(onnx_dir, threads)
        self.config = onnx_model_config(onnx_dir)
        self.inference_defaults = onnx_inference_defaults(onnx_dir)

    def to_input(self, crop: torch.Tensor) -> torch.Tensor:
        """The 1x3xHxW crop (uint8 or float) as the graphs take it: float32, contiguous."""
        return crop.float().contiguous()
