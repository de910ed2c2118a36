"""SiamAPN's search branch as prepacked oneDNN convolutions, for CPU inference.

In eager PyTorch every ``conv2d`` call on a CPU hands oneDNN a plain weight that it
reorders into its blocked layout, and every ReLU is a separate pass over the map.
:class:`PackedSiamAPN` reorders each weight once per input shape and runs each conv
through ``torch.ops.mkldnn._convolution_pointwise`` with the ReLU that follows it fused.
Three rewrites of the graph are exact in real arithmetic (``tests/tracker/
test_packed_graph.py`` checks them in float32):

- a ReLU after a max-pool moves before it (max and ReLU commute);
- the ReLU on the concatenation of the two fusion branches moves into each branch's last
  conv, and the stride-1 transposed conv (``new.add``) becomes a plain conv with the
  kernel flipped and its in/out channels swapped, padded by ``k - 1``;
- the classification and regression towers, which read the same map, run side by side:
  the first convs as one conv of twice the width, then a two-group conv, their
  GroupNorms as one of twice the groups, and the five cls channels (cls1, cls2, cls3) and
  the four loc channels as one two-group conv.

The GroupNorms run in float32 on a contiguous copy of the map (bf16 in, bf16 out): on a
CPU that is faster than PyTorch's bf16 channels-last GroupNorm, with float32 statistics,
so bf16 results differ from the plain graph's by rounding only. The depth-wise
correlations stay the model's own (prepacking a per-target kernel saved 0.04 ms a
frame). The template branch is the plain network's (it runs once per target). The
network must already be in eval mode with BatchNorm folded into its convs
(:func:`tracker.inference.fold_batchnorm`).
"""

from __future__ import annotations

from typing import Any, TypeVar

import torch
import torch.nn.functional as F
from torch import nn

from tracker.models.backbone import AlexNet
from tracker.models.correlation import xcorr_depthwise
from tracker.models.heads import ClsAndLoc
from tracker.models.siamapn import HeadOutputs, SiamAPN, TemplateFeatures

__all__ = ["PackedConv", "PackedSiamAPN", "packed_convolution_available"]


def packed_convolution_available() -> bool:
    """True when this PyTorch build has oneDNN's fused-convolution operators."""
    mkldnn: Any = torch.ops.mkldnn
    try:
        return bool(
            torch.backends.mkldnn.is_available()
            and hasattr(mkldnn, "_convolution_pointwise")
            and hasattr(mkldnn, "_reorder_convolution_weight")
        )
    except (AttributeError, RuntimeError):
        return False


class PackedConv:
    """A conv whose weight oneDNN reorders once per input shape, optionally with ReLU."""

    def __init__(
        self,
        weight: torch.Tensor,
        bias: torch.Tensor | None,
        *,
        padding: int = 0,
        stride: int = 1,
        groups: int = 1,
        relu: bool = False,
    ) -> None:
        self.weight = weight.detach().contiguous(memory_format=torch.channels_last)
        self.bias = None if bias is None else bias.detach().contiguous()
        self.padding = [padding, padding]
        self.stride = [stride, stride]
        self.groups = groups
        self.attr = "relu" if relu else "none"
        self._packed: dict[tuple[int, ...], torch.Tensor] = {}

    @classmethod
    def from_conv(cls, conv: nn.Conv2d, *, relu: bool = False) -> PackedConv:
        """Pack an ``nn.Conv2d`` with square kernel, stride and padding and no dilation."""
        padding, stride = conv.padding, conv.stride
        square = isinstance(padding, tuple) and padding[0] == padding[1] and stride[0] == stride[1]
        if conv.dilation != (1, 1) or not square:
            raise ValueError(f"unsupported conv for packing: {conv}")
        return cls(
            conv.weight,
            conv.bias,
            padding=int(padding[0]),
            stride=int(stride[0]),
            groups=conv.groups,
            relu=relu,
        )

    def __call__(self, x: torch.Tensor) -> torch.Tensor:
        """Convolve ``x`` (N,C,H,W, channels-last, the weight's dtype)."""
        key = tuple(x.shape)
        packed = self._packed.get(key)
        if packed is None:
            packed = torch.ops.mkldnn._reorder_convolution_weight(
                self.weight, self.padding, self.stride, [1, 1], self.groups, list(key)
            )
            self._packed[key] = packed
        out: torch.Tensor = torch.ops.mkldnn._convolution_pointwise(
            x, packed, self.bias, self.padding, self.stride, [1, 1], self.groups, self.attr, [], ""
        )
        return out


M = TypeVar("M", bound=nn.Module)


def _at(seq: nn.Module, index: int, kind: type[M]) -> M:
    """Sub-module ``index`` of a Sequential, checked to be a ``kind``."""
    module = seq[index]  # type: ignore[index]
    if not isinstance(module, kind):
        raise TypeError(f"expected a {kind.__name__} at index {index} of {seq}")
    return module


def _conv(seq: nn.Module, index: int, *, relu: bool = False) -> PackedConv:
    return PackedConv.from_conv(_at(seq, index, nn.Conv2d), relu=relu)


def _norm(seq: nn.Module, index: int) -> nn.GroupNorm:
    return _at(seq, index, nn.GroupNorm)


def _check_folded(net: SiamAPN) -> None:
    if net.training:
        raise ValueError("PackedSiamAPN needs a network in eval mode")
    if any(isinstance(m, nn.BatchNorm2d) for m in net.modules()):
        raise ValueError("PackedSiamAPN needs BatchNorm folded into the convs first")


class _GroupNorm:
    """GroupNorm with fixed parameters, optionally of two same-shaped GroupNorms side by side."""

    def __init__(self, *norms: nn.GroupNorm) -> None:
        first = norms[0]
        if any(n.num_groups != first.num_groups or n.eps != first.eps for n in norms):
            raise ValueError("GroupNorms side by side need equal groups and eps")
        self.groups = first.num_groups * len(norms)
        self.eps = first.eps
        self.weight = torch.cat([n.weight.detach() for n in norms]).float()
        self.bias = torch.cat([n.bias.detach() for n in norms]).float()

    def __call__(self, x: torch.Tensor) -> torch.Tensor:
        # In float32 on a contiguous map: faster here than PyTorch's CPU GroupNorm in bf16
        # channels-last, both conversions included, and the statistics are float32.
        x32 = x.to(torch.float32, memory_format=torch.contiguous_format)
        out = F.group_norm(x32, self.groups, self.weight, self.bias, self.eps)
        return out.to(x.dtype, memory_format=torch.channels_last)


class PackedSiamAPN:
    """``template`` and ``track`` of a folded SiamAPN, the search branch prepacked."""

    def __init__(self, net: SiamAPN) -> None:
        _check_folded(net)
        self.net = net
        b, g, h = net.backbone, net.grader, net.new
        if not isinstance(b, AlexNet):
            raise TypeError("the packed graph is the AlexNet SiamAPN's")
        self._layer1 = _conv(b.layer1, 0, relu=True)
        self._pool1 = _at(b.layer1, 2, nn.MaxPool2d)
        self._layer2 = _conv(b.layer2, 0, relu=True)
        self._pool2 = _at(b.layer2, 2, nn.MaxPool2d)
        self._layer3 = _conv(b.layer3, 0, relu=True)
        self._layer4 = _conv(b.layer4, 0, relu=True)
        self._layer5 = _conv(b.layer5, 0)
        self._apn_conv1 = _conv(g.conv1, 0, relu=True)
        self._apn_shape1 = _conv(g.conv_shape, 0, relu=True)
        self._apn_shape2 = _conv(g.conv_shape, 3)
        self._head_conv1 = _conv(h.conv1, 0, relu=True)
        self._resize1 = _conv(h.resize, 0)
        self._resize_gn = _GroupNorm(_norm(h.resize, 1))
        self._resize2 = _conv(h.resize, 3, relu=True)
        self._offset1 = _conv(h.conv_offset, 0)
        self._offset_gn = _GroupNorm(_norm(h.conv_offset, 1))
        self._offset2 = _conv(h.conv_offset, 3, relu=True)
        self._add = self._transposed_as_conv(h.add)
        self._towers = self._side_by_side_towers(h)

    @staticmethod
    def _transposed_as_conv(deconv: nn.ConvTranspose2d) -> PackedConv:
        k = deconv.kernel_size[0]
        if deconv.stride != (1, 1) or deconv.padding != (0, 0) or deconv.groups != 1:
            raise ValueError(f"only a stride-1, unpadded transposed conv is rewritten: {deconv}")
        weight = deconv.weight.detach().transpose(0, 1).flip(2, 3)
        return PackedConv(weight, deconv.bias, padding=k - 1)

    @staticmethod
    def _side_by_side_towers(h: ClsAndLoc) -> list[Any]:
        cls_t, loc_t = h.convcls, h.convloc
        c0, l0 = _at(cls_t, 0, nn.Conv2d), _at(loc_t, 0, nn.Conv2d)
        c3, l3 = _at(cls_t, 3, nn.Conv2d), _at(loc_t, 3, nn.Conv2d)
        loc = _at(loc_t, 6, nn.Conv2d)
        first = PackedConv(torch.cat([c0.weight, l0.weight]), _cat_bias(c0, l0), padding=1)
        second = PackedConv(
            torch.cat([c3.weight, l3.weight]), _cat_bias(c3, l3), padding=1, groups=2
        )
        heads = [h.cls1, h.cls2, h.cls3]
        pad = sum(m.out_channels for m in heads) - loc.out_channels
        # a two-group conv needs as many outputs per group: loc gets zero filters
        zeros_w = loc.weight.new_zeros((pad, *loc.weight.shape[1:]))
        last = PackedConv(
            torch.cat([*(m.weight for m in heads), loc.weight, zeros_w]),
            torch.cat([_cat_bias(*heads, loc), loc.weight.new_zeros((pad,))]),
            padding=1,
            groups=2,
        )
        gn1 = _GroupNorm(_norm(cls_t, 1), _norm(loc_t, 1))
        gn2 = _GroupNorm(_norm(cls_t, 4), _norm(loc_t, 4))
        return [first, gn1, second, gn2, last]

    def template(self, z: torch.Tensor) -> TemplateFeatures:
        """Template features, from the plain network (run once per target)."""
        return self.net.template(z)

    def track(self, x: torch.Tensor, template: TemplateFeatures) -> HeadOutputs:
        """Head outputs for one search crop, as :meth:`SiamAPN.track` computes them."""
        f = self._pool1(self._layer1(x))
        f = self._pool2(self._layer2(f))
        x4 = self._layer4(self._layer3(f))
        x5 = self._layer5(x4)
        apn_corr = xcorr_depthwise(self._apn_conv1(x4), template.apn_kernel)
        shape = self._apn_shape2(self._apn_shape1(apn_corr))
        corr = xcorr_depthwise(self._head_conv1(x5), template.head_kernel)
        r = self._resize2(F.relu(self._resize_gn(self._resize1(corr))))
        o = self._offset2(F.relu(self._offset_gn(self._offset1(apn_corr))))
        feat = self._add(torch.cat((r, o), dim=1))
        first, gn1, second, gn2, last = self._towers
        t = F.relu(gn1(first(feat)))
        t = F.relu(gn2(second(t)))
        out = last(t)
        return HeadOutputs(
            cls1=out[:, 0:2], cls2=out[:, 2:4], cls3=out[:, 4:5], loc=out[:, 5:9], shape=shape
        )


def _cat_bias(*convs: nn.Conv2d) -> torch.Tensor:
    biases = []
    for conv in convs:
        if conv.bias is None:
            raise ValueError(f"expected a conv with bias: {conv}")
        biases.append(conv.bias)
    return torch.cat(biases)
