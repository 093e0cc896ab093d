"""The network's forward pass at inference: ONNX Runtime where it is installed, torch otherwise.

Torch's eager mode spends much of this network's time between its thousand small kernels: on the two
cores of this machine the `lite` network takes 87 ms a frame eagerly and 30 ms as an ONNX graph in
ONNX Runtime on one core (bench/posenet.py, `fps`), outputs equal to 1e-5. The graph is exported
from the checkpoint's own module (nothing is downloaded) the first time a checkpoint is used and kept
in the user's cache, named by the checkpoint's hash so a retrained file never meets a stale graph.
"""

from __future__ import annotations

import hashlib
import io
import warnings
from pathlib import Path

import numpy as np
import torch

from domains.atomic import write_bytes
from domains.meshes import cache_dir

OUTPUTS = ("cls", "box", "rot", "trans")
ENGINES = ("auto", "onnxruntime", "torch")


class TorchEngine:
    name = "torch"

    def __init__(self, model: torch.nn.Module):
        self.model = model

    @torch.inference_mode()
    def __call__(self, x: np.ndarray) -> dict[str, torch.Tensor]:
        return {k: v[0] for k, v in self.model(torch.from_numpy(x)).items()}


class _Outputs(torch.nn.Module):
    """The model with its dict of outputs as a tuple, the form an ONNX graph has."""

    def __init__(self, model: torch.nn.Module):
        super().__init__()
        self.model = model

    def forward(self, x: torch.Tensor):
        out = self.model(x)
        return tuple(out[k] for k in OUTPUTS)


def export_onnx(model: torch.nn.Module, input_hw: tuple[int, int]) -> bytes:
    buffer = io.BytesIO()
    # the tracer warns about the TF-style padding's shape arithmetic: fixed by the fixed input size
    with torch.no_grad(), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        torch.onnx.export(
            _Outputs(model).eval(),
            (torch.zeros(1, 3, *input_hw),),
            buffer,
            input_names=["image"],
            output_names=list(OUTPUTS),
            opset_version=17,
            dynamo=False,
        )
    return buffer.getvalue()


class OnnxEngine:
    name = "onnxruntime"

    def __init__(self, model: torch.nn.Module, input_hw: tuple[int, int], checkpoint: Path):
        import onnxruntime as ort

        digest = hashlib.sha256(Path(checkpoint).read_bytes()).hexdigest()[:20]
        path = cache_dir("onnx") / f"{digest}-torch{torch.__version__.split('+')[0]}.onnx"
        if not path.exists():
            write_bytes(path, export_onnx(model, input_hw))
        options = ort.SessionOptions()
        # one core is left to the edge field, drawn beside the network (plugin.py); a benchmark worker
        # that asked torch for one thread gets one here too
        options.intra_op_num_threads = max(1, torch.get_num_threads() - 1)
        options.log_severity_level = 3
        # no busy-waiting between runs: the marker, the edges and the search want these cores next
        options.add_session_config_entry("session.intra_op.allow_spinning", "0")
        self.session = ort.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])
        self.graph = path

    def __call__(self, x: np.ndarray) -> dict[str, torch.Tensor]:
        values = self.session.run(list(OUTPUTS), {"image": np.ascontiguousarray(x, np.float32)})
        return {k: torch.from_numpy(v[0]) for k, v in zip(OUTPUTS, values, strict=True)}


def engine(kind: str, model: torch.nn.Module, input_hw: tuple[int, int], checkpoint: Path):
    """`auto`: ONNX Runtime when it is installed (the posenet extra has it), else torch."""
    if kind not in ENGINES:
        raise ValueError(f"unknown posenet engine {kind!r}; available: {', '.join(ENGINES)}")
    if kind == "torch":
        return TorchEngine(model)
    try:
        import onnx  # noqa: F401  (the exporter needs it)
        import onnxruntime  # noqa: F401
    except ImportError as exc:
        if kind == "onnxruntime":
            raise RuntimeError(f"posenet engine onnxruntime needs {exc.name} (pip install '.[posenet]')") from exc
        return TorchEngine(model)
    return OnnxEngine(model, input_hw, checkpoint)
