"""Export a torch module to ONNX and check it against onnxruntime (notebook 03).

`export_onnx` works for any module whose inputs are tensors with a batch dimension first (the image tower, the
mapping MLP): the batch size stays dynamic.  It uses ``torch.onnx.export(..., dynamo=True)`` (needs onnxscript;
large models get their weights in an external ``<name>.onnx.data`` file beside the graph) and falls back to the
TorchScript exporter when that fails.  Files are written to a temporary folder and moved into place, so a reader
never sees a half-written model.  `onnx_parity` runs the file with onnxruntime on given inputs and returns the
largest absolute difference to the torch module.
"""
from __future__ import annotations

import os
import shutil
import tempfile
import warnings
from pathlib import Path

import numpy as np
import torch


def export_onnx(module, example_inputs: tuple, path, input_names=("input",), output_names=("output",),
                dynamic_batch: bool = True, opset: int | None = None, exporter: str = "dynamo") -> Path:
    """Export ``module`` (in eval mode) traced on ``example_inputs`` to ``path``; returns ``path``.

    ``dynamic_batch`` keeps dimension 0 of every input free.  ``exporter`` is the one tried first ("dynamo" or
    "torchscript"; the TorchScript exporter takes under a second for a small MLP where the dynamo one takes tens of
    seconds on a busy 2-core CPU).  Raises RuntimeError when neither exporter works.
    """
    path = Path(path)
    if path.suffix != ".onnx":
        raise ValueError(f"an ONNX file name must end in .onnx, got {path}")
    module = module.eval()
    inputs = tuple(example_inputs)
    if len(input_names) != len(inputs):
        raise ValueError(f"{len(inputs)} example inputs but {len(input_names)} input names")
    if exporter not in ("dynamo", "torchscript"):
        raise ValueError(f"exporter must be 'dynamo' or 'torchscript', got {exporter!r}")
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".tmp-{path.name}-", dir=path.parent))
    errors = []
    try:
        target = tmp / path.name
        try:
            if exporter == "torchscript":
                raise RuntimeError("TorchScript exporter asked for first")
            kwargs = {"opset_version": opset} if opset else {}
            dyn = tuple({0: torch.export.Dim("batch")} for _ in inputs) if dynamic_batch else None
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                program = torch.onnx.export(module, inputs, dynamo=True, input_names=list(input_names),
                                            output_names=list(output_names), dynamic_shapes=dyn, verbose=False,
                                            **kwargs)
            program.save(str(target))
        except Exception as exc:  # no onnxscript, or an op the dynamo exporter cannot translate
            errors.append(f"dynamo exporter: {exc}")
            for f in tmp.iterdir():
                f.unlink()
            axes = {n: {0: "batch"} for n in (*input_names, *output_names)} if dynamic_batch else None
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    torch.onnx.export(module, inputs, str(target), dynamo=False, input_names=list(input_names),
                                      output_names=list(output_names), dynamic_axes=axes, opset_version=opset or 17)
            except Exception as exc2:
                errors.append(f"TorchScript exporter: {exc2}")
                raise RuntimeError("ONNX export failed; " + "; ".join(errors)) from exc2
        # the graph last, so that its external data (if any) is in place before the graph is visible
        for f in sorted(tmp.iterdir(), key=lambda p: p.name == path.name):
            os.replace(f, path.parent / f.name)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return path


def onnx_session(path):
    """An onnxruntime CPU session of an ONNX file (a clear error without onnxruntime)."""
    try:
        import onnxruntime as ort
    except ImportError as exc:  # pragma: no cover - in the [real] extra
        raise ImportError("running ONNX models needs onnxruntime: pip install onnxruntime") from exc
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = max(1, int(os.environ.get("OMP_NUM_THREADS", "1") or 1))
    return ort.InferenceSession(str(path), sess_options=opts, providers=["CPUExecutionProvider"])


def onnx_parity(module, path, inputs: tuple) -> float:
    """Largest absolute difference between ``module(*inputs)`` and onnxruntime running ``path`` on the same inputs."""
    sess = onnx_session(path)
    feeds = {i.name: np.asarray(x.detach().cpu().numpy() if torch.is_tensor(x) else x, dtype=np.float32)
             for i, x in zip(sess.get_inputs(), inputs)}
    got = sess.run(None, feeds)
    with torch.no_grad():
        ref = module.eval()(*[torch.as_tensor(x) for x in inputs])
    refs = ref if isinstance(ref, (tuple, list)) else (ref,)
    return max(float(np.abs(np.asarray(g) - r.detach().cpu().numpy()).max()) for g, r in zip(got, refs))
