"""ONNX export of trained estimators and ONNX Runtime inference.

:func:`export_onnx` writes a trained model (:class:`~forcesense.learned.train.TrainResult`)
with its normalization, so the graph takes *raw* features and returns targets in their
*original* units, and carries an opaque, caller-given ``metadata`` dict (e.g. the feature
spec) as a JSON string. MLPs are written node by node with ``onnx.helper`` (Sub, Div, Gemm,
Tanh/Relu, Mul, Add); sequence models (GRU and conv) go through torch's TorchScript-based
exporter (``torch.onnx.export(dynamo=False)``), which needs no extra package. ONNX graphs
compute in float32. :class:`OnnxEstimator` runs a file with ONNX Runtime (one thread). The
pure-NumPy path for MLPs: :mod:`forcesense.learned.numpy_mlp`.
"""

from __future__ import annotations

import copy
import io
import json
import os
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from forcesense._atomic import atomic_write_bytes
from forcesense._validate import FloatArray, as_float_array
from forcesense.errors import InputError, MissingDependencyError
from forcesense.learned.numpy_mlp import (
    META_KEY,
    MODEL_KEY,
    ModelFileError,
    metadata_json,
    mlp_layers,
)

__all__ = ["OnnxEstimator", "export_onnx"]

ONNX_OPSET = 17
ONNX_IR_VERSION = 8


def _require(package: str) -> Any:
    try:
        if package == "onnx":
            import onnx

            return onnx
        import onnxruntime

        return onnxruntime
    except ImportError:
        raise MissingDependencyError(package, "learn") from None


def _mlp_onnx(result: Any, onnx: Any) -> Any:
    """Build the ONNX graph of an MLP with its normalization, node by node."""
    from onnx import TensorProto, helper, numpy_helper

    ws, bs, activation = mlp_layers(result)
    d_in, d_out = ws[0].shape[1], ws[-1].shape[0]

    def init(name: str, value: ArrayLike) -> Any:
        return numpy_helper.from_array(np.asarray(value, dtype=np.float32), name)

    inits = [
        init("x_mean", result.x_mean),
        init("x_std", result.x_std),
        init("y_mean", result.y_mean),
        init("y_std", result.y_std),
    ]
    nodes = [
        helper.make_node("Sub", ["features", "x_mean"], ["x_centered"]),
        helper.make_node("Div", ["x_centered", "x_std"], ["h_in"]),
    ]
    h = "h_in"
    act = "Tanh" if activation == "tanh" else "Relu"
    for i, (w, b) in enumerate(zip(ws, bs, strict=True)):
        inits += [init(f"W{i}", w), init(f"b{i}", b)]
        nodes.append(helper.make_node("Gemm", [h, f"W{i}", f"b{i}"], [f"z{i}"], transB=1))
        h = f"z{i}"
        if i < len(ws) - 1:
            nodes.append(helper.make_node(act, [h], [f"a{i}"]))
            h = f"a{i}"
    nodes += [
        helper.make_node("Mul", [h, "y_std"], ["y_scaled"]),
        helper.make_node("Add", ["y_scaled", "y_mean"], ["targets"]),
    ]
    graph = helper.make_graph(
        nodes,
        "forcesense_mlp",
        [helper.make_tensor_value_info("features", TensorProto.FLOAT, ["N", d_in])],
        [helper.make_tensor_value_info("targets", TensorProto.FLOAT, ["N", d_out])],
        initializer=inits,
    )
    model = helper.make_model(
        graph,
        opset_imports=[helper.make_opsetid("", ONNX_OPSET)],
        producer_name="forcesense",
        ir_version=ONNX_IR_VERSION,
    )
    info = {
        "kind": "mlp",
        "d_in": int(d_in),
        "d_out": int(d_out),
        "hidden": list(result.model_cfg.hidden),
        "activation": activation,
    }
    return model, info


def _sequence_onnx(result: Any, onnx: Any) -> Any:
    """Export a sequence model with its normalization through torch's TorchScript exporter."""
    from forcesense.learned.models import SequenceConfig, require_torch

    torch = require_torch()
    cfg = result.model_cfg
    if not isinstance(cfg, SequenceConfig):
        raise InputError(f"cannot export model_cfg {type(cfg).__name__} to ONNX", field="result")

    class Normalized(torch.nn.Module):  # type: ignore[name-defined,misc]
        def __init__(self, inner: Any) -> None:
            super().__init__()
            self.inner = inner
            for name in ("x_mean", "x_std", "y_mean", "y_std"):
                value = torch.tensor(np.asarray(getattr(result, name)), dtype=torch.float32)
                self.register_buffer(name, value)

        def forward(self, x: Any) -> Any:
            y = self.inner((x - self.x_mean) / self.x_std)
            return y * self.y_std + self.y_mean

    wrapped = Normalized(copy.deepcopy(result.model).float().eval()).eval()
    dummy = torch.zeros(1, cfg.window, result.x_mean.shape[0])
    buf = io.BytesIO()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            torch.onnx.export(
                wrapped,
                (dummy,),
                buf,
                dynamo=False,
                input_names=["features"],
                output_names=["targets"],
                dynamic_axes={"features": {0: "N"}, "targets": {0: "N"}},
                opset_version=ONNX_OPSET,
            )
    except Exception as exc:  # the exporter raises many types
        raise InputError(
            f"torch could not export the {cfg.kind!r} sequence model to ONNX "
            f"({type(exc).__name__}: {exc}); use the torch model (TrainResult.predict) instead",
            field="result",
        ) from None
    model = onnx.load_from_string(buf.getvalue())
    info = {
        "kind": cfg.kind,
        "d_in": int(result.x_mean.shape[0]),
        "d_out": int(result.y_mean.shape[0]),
        "window": int(cfg.window),
        "hidden": int(cfg.hidden),
    }
    return model, info


def export_onnx(result: Any, path: str | os.PathLike[str], *, metadata: Mapping[str, Any]) -> Path:
    """Write ``result`` as an ONNX model (float32) with normalization and metadata, atomically.

    Input ``features``: raw features ``(N, d_in)`` (MLP) or ``(N, window, d_in)`` (sequence);
    output ``targets``: ``(N, d_out)`` in the targets' original units. ``metadata`` is stored as
    the JSON string of the ``metadata_props`` key ``forcesense_metadata``; the architecture as
    that of ``forcesense_model``.

    Args:
        result: a :class:`~forcesense.learned.train.TrainResult` (MLP, GRU or conv).
        path: the ``.onnx`` file.
        metadata: JSON-serializable dict stored verbatim.

    Returns:
        The path written.

    Raises:
        InputError: metadata not JSON-serializable, or the exporter failed.
        MissingDependencyError: torch or onnx is not installed.
    """
    meta = metadata_json(metadata)
    onnx = _require("onnx")
    from forcesense.learned.models import MLPConfig

    if isinstance(getattr(result, "model_cfg", None), MLPConfig):
        model, info = _mlp_onnx(result, onnx)
    else:
        model, info = _sequence_onnx(result, onnx)
    onnx.helper.set_model_props(model, {META_KEY: meta, MODEL_KEY: json.dumps(info)})
    onnx.checker.check_model(model)
    return atomic_write_bytes(path, model.SerializeToString())


class OnnxEstimator:
    """ONNX Runtime inference (CPU, one thread) of a model written by :func:`export_onnx`."""

    def __init__(self, session: Any, source: str) -> None:
        """Wrap an ``onnxruntime.InferenceSession``; use :meth:`load` instead."""
        self._session = session
        self._source = source
        inputs, outputs = session.get_inputs(), session.get_outputs()
        if len(inputs) != 1 or len(outputs) < 1:
            raise ModelFileError(
                f"expected 1 input and at least 1 output, got {len(inputs)} and {len(outputs)}",
                path=source,
            )
        self._input = inputs[0].name
        self._outputs = [outputs[0].name]
        dims = list(inputs[0].shape)[1:]
        if not dims or not all(isinstance(d, int) and d > 0 for d in dims):
            raise ModelFileError(
                f"input {self._input!r} must have fixed trailing dimensions, got {inputs[0].shape}",
                path=source,
            )
        self._sample_shape = tuple(int(d) for d in dims)
        props = session.get_modelmeta().custom_metadata_map
        try:
            self._metadata = json.loads(props.get(META_KEY, "{}"))
            self._info = json.loads(props.get(MODEL_KEY, "{}"))
        except json.JSONDecodeError as exc:
            raise ModelFileError(f"metadata is not valid JSON: {exc}", path=source) from None
        if not isinstance(self._metadata, dict) or not isinstance(self._info, dict):
            raise ModelFileError("metadata must be a JSON object", path=source)

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> OnnxEstimator:
        """Open ``path`` with ONNX Runtime (CPU, intra- and inter-op threads 1).

        Raises:
            ModelFileError: missing, corrupted or unsupported file; the message names it.
            MissingDependencyError: onnxruntime is not installed.
        """
        ort = _require("onnxruntime")
        p = Path(path)
        try:
            data = p.read_bytes()
        except OSError as exc:
            raise ModelFileError(f"cannot read the model file ({exc})", path=p) from None
        opts = ort.SessionOptions()
        opts.intra_op_num_threads = 1
        opts.inter_op_num_threads = 1
        opts.log_severity_level = 3
        try:
            session = ort.InferenceSession(data, opts, providers=["CPUExecutionProvider"])
        except Exception as exc:  # onnxruntime raises its own pybind types
            raise ModelFileError(
                f"not a valid ONNX model, it is corrupted or truncated ({type(exc).__name__}: "
                f"{str(exc).strip()[:300]})",
                path=p,
            ) from None
        return cls(session, str(p))

    @property
    def sample_shape(self) -> tuple[int, ...]:
        """Shape of one input sample: ``(d_in,)`` or ``(window, d_in)``."""
        return self._sample_shape

    @property
    def metadata(self) -> dict[str, Any]:
        """The caller's metadata dict saved with the model (a copy)."""
        return copy.deepcopy(self._metadata)

    @property
    def model_info(self) -> dict[str, Any]:
        """Architecture written by :func:`export_onnx` (kind, sizes), empty if absent."""
        return copy.deepcopy(self._info)

    def predict(self, X: ArrayLike) -> FloatArray:
        """Predict a batch ``(N, *sample_shape)`` -> ``(N, d_out)`` float64, original units.

        Raises:
            ShapeError: wrong shape or feature count.
            NonFiniteError: NaN/Inf in ``X``.
        """
        x = as_float_array(X, "X", shape=(None, *self._sample_shape))
        out = self._session.run(self._outputs, {self._input: x.astype(np.float32)})[0]
        return np.asarray(out, dtype=np.float64)

    def __call__(self, x: ArrayLike) -> FloatArray:
        """Predict one sample ``sample_shape`` -> ``(d_out,)``, or a batch as :meth:`predict`."""
        arr = as_float_array(x, "x")
        if arr.shape == self._sample_shape:
            out = self._session.run(self._outputs, {self._input: arr[None].astype(np.float32)})
            return np.asarray(out[0][0], dtype=np.float64)
        return self.predict(arr)
