"""A plain re-statement of the official per-frame procedure (spec section 6), for tests.

Written from the spec independently of ``tracker/``'s crop, anchors and post-processing.
It uses only the layers of a SiamAPN module, and recomputes the template-side convs
(``grader.conv2``, ``new.conv2``) every frame as the official code does.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
import torch
import torch.nn.functional as F

EXEMPLAR, INSTANCE, CONTEXT = 127, 287, 0.5
PENALTY_K, WINDOW_INFLUENCE, LR = 0.08, 0.4364, 0.302
W1, W2, W3 = 1.18, 1.0, 1.0


def _xcorr(x: torch.Tensor, k: torch.Tensor) -> torch.Tensor:
    b, c = k.shape[:2]
    out = F.conv2d(
        x.reshape(1, b * c, *x.shape[2:]), k.reshape(b * c, 1, *k.shape[2:]), groups=b * c
    )
    return out.reshape(b, c, *out.shape[2:])


def subwindow(im, pos, model_sz, original_sz, avg_chans):
    """The official get_subwindow: pad the whole image with the channel mean, then crop."""
    sz = original_sz
    r, c, k = im.shape
    cc = (original_sz + 1) / 2
    xmin = np.floor(pos[0] - cc + 0.5)
    xmax = xmin + sz - 1
    ymin = np.floor(pos[1] - cc + 0.5)
    ymax = ymin + sz - 1
    left = int(max(0.0, -xmin))
    top = int(max(0.0, -ymin))
    right = int(max(0.0, xmax - c + 1))
    bottom = int(max(0.0, ymax - r + 1))
    xmin, xmax, ymin, ymax = xmin + left, xmax + left, ymin + top, ymax + top
    if any((top, bottom, left, right)):
        te = np.zeros((r + top + bottom, c + left + right, k), np.uint8)
        te[top : top + r, left : left + c, :] = im
        if top:
            te[0:top, left : left + c, :] = avg_chans
        if bottom:
            te[r + top :, left : left + c, :] = avg_chans
        if left:
            te[:, 0:left, :] = avg_chans
        if right:
            te[:, c + left :, :] = avg_chans
        patch = te[int(ymin) : int(ymax + 1), int(xmin) : int(xmax + 1), :]
    else:
        patch = im[int(ymin) : int(ymax + 1), int(xmin) : int(xmax + 1), :]
    if model_sz != original_sz:
        patch = cv2.resize(patch, (model_sz, model_sz))
    return torch.from_numpy(patch.transpose(2, 0, 1)[np.newaxis].astype(np.float32))


class OfficialReference:
    """init(img, box) / track(img) -> [x, y, w, h], exactly as the spec's section 6."""

    def __init__(self, model):
        self.model = model.eval()
        h = np.hanning(21)
        self.window = np.outer(h, h).flatten()

    def init(self, img, bbox):
        self.center = np.array([bbox[0] + (bbox[2] - 1) / 2, bbox[1] + (bbox[3] - 1) / 2])
        self.size = np.array([bbox[2], bbox[3]], dtype=np.float64)
        wz = self.size[0] + CONTEXT * np.sum(self.size)
        hz = self.size[1] + CONTEXT * np.sum(self.size)
        sz = round(np.sqrt(wz * hz))
        self.avg = np.mean(img, axis=(0, 1))
        with torch.no_grad():
            self.z4, self.z5 = self.model.backbone(
                subwindow(img, self.center, EXEMPLAR, sz, self.avg)
            )

    def _network(self, x):
        m = self.model
        x4, x5 = m.backbone(x)
        a = _xcorr(m.grader.conv1(x4), m.grader.conv2(self.z4))
        d = m.grader.conv_shape(a)
        c = _xcorr(m.new.conv1(x5), m.new.conv2(self.z5))
        fused = torch.cat((m.new.resize(c), m.new.conv_offset(a)), 1)
        f = m.new.add(F.relu(fused))
        cf = m.new.convcls(f)
        return m.new.cls1(cf), m.new.cls2(cf), m.new.cls3(cf), m.new.convloc(f), d

    def _anchors(self, d):
        d = d[0].numpy().astype(np.float64) * 143.0
        anchors = np.zeros((441, 4))
        for i in range(21):
            for j in range(21):
                k = i * 21 + j
                left, right, top, bottom = d[0, i, j], d[1, i, j], d[2, i, j], d[3, i, j]
                anchors[k] = (
                    8 * j - 80 + (right - left) / 2,
                    8 * i - 80 + (bottom - top) / 2,
                    left + right,
                    top + bottom,
                )
        return anchors

    def track(self, img):
        wz = self.size[0] + CONTEXT * np.sum(self.size)
        hz = self.size[1] + CONTEXT * np.sum(self.size)
        sz = np.sqrt(wz * hz)
        scale_z = EXEMPLAR / sz
        sx = sz * (INSTANCE / EXEMPLAR)
        x = subwindow(img, self.center, INSTANCE, round(sx), self.avg)
        with torch.no_grad():
            cls1, cls2, cls3, loc, d = self._network(x)
        p1 = F.softmax(cls1[0].reshape(2, -1), dim=0)[1].double().numpy()
        p2 = F.softmax(cls2[0].reshape(2, -1), dim=0)[1].double().numpy()
        q3 = cls3[0].reshape(-1).double().numpy()
        score = (W1 * p1 + W2 * p2 + W3 * q3) / 3
        anchors = self._anchors(d)
        delta = loc[0].reshape(4, -1).double().numpy()
        box = np.zeros((4, 441))
        box[0] = delta[0] * anchors[:, 2] + anchors[:, 0]
        box[1] = delta[1] * anchors[:, 3] + anchors[:, 1]
        box[2] = np.exp(delta[2]) * anchors[:, 2]
        box[3] = np.exp(delta[3]) * anchors[:, 3]

        def change(r):
            return np.maximum(r, 1.0 / (r + 1e-5))

        def size_of(w, h):
            pad = (w + h) * 0.5
            return np.sqrt((w + pad) * (h + pad))

        s_c = change(
            size_of(box[2], box[3]) / size_of(self.size[0] * scale_z, self.size[1] * scale_z)
        )
        r_c = change((self.size[0] / (self.size[1] + 1e-5)) / (box[2] / (box[3] + 1e-5)))
        penalty = np.exp(-(r_c * s_c - 1) * PENALTY_K)
        pscore = penalty * score * (1 - WINDOW_INFLUENCE) + self.window * WINDOW_INFLUENCE
        best = int(np.argmax(pscore))
        bbox = box[:, best] / scale_z
        lr = penalty[best] * score[best] * LR
        cx, cy = bbox[0] + self.center[0], bbox[1] + self.center[1]
        width = self.size[0] * (1 - lr) + bbox[2] * lr
        height = self.size[1] * (1 - lr) + bbox[3] * lr
        cx = max(0, min(cx, img.shape[1]))
        cy = max(0, min(cy, img.shape[0]))
        width = max(10, min(width, img.shape[1]))
        height = max(10, min(height, img.shape[0]))
        self.center = np.array([cx, cy])
        self.size = np.array([width, height])
        assert math.isfinite(cx)
        return [cx - width / 2, cy - height / 2, width, height], float(score[best])
