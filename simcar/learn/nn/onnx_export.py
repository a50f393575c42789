"""`simcar export-model`: a trained MLP ensemble (tdnn, bp, narx) as one ONNX graph, float64.

Inputs: `features` (N, taps, F), raw SI values of the model's features in model.json's
order, oldest row first (row taps-1 is the current tick); NARX also `past_errors`
(N, q), e = nominal command - measured steering-wheel angle in rad, oldest first.
Inside the graph: the standardisation, the members (weights stacked on a leading axis,
tanh 8 -> tanh 6 -> linear, as `simcar.learn.nn.infer.forward_standardised`), their mean
and the target's de-standardisation. Output: `predicted_error_rad` (N,), e(t + horizon).
The graph is built with `onnx.helper` from the safetensors weights; no torch.
"""
from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from simcar import __version__
from simcar.output.json_format import dumps
from simcar.errors import SimcarError
from simcar.logs import Log
from simcar.output.atomic import atomic_write
from simcar.learn.nn.artifact import ModelArtifact, check_compatible, load_artifact
from simcar.learn.nn.data import ERROR_COLUMNS, Windows, steering_error
from simcar.learn.nn.infer import predict_windows

OPSET = 17
INPUT, ERRORS, OUTPUT = "features", "past_errors", "predicted_error_rad"
LATENCY_CALLS = 2000


def _onnx():
    try:
        import onnx
        from onnx import helper, numpy_helper
    except ImportError:
        raise SimcarError("export-model needs the 'onnx' extra: pip install 'simcar[onnx]'") from None
    return onnx, helper, numpy_helper


def build_model(art: ModelArtifact):
    """The ONNX ModelProto of `art` (SimcarError for the LSTM, which this exporter does not cover)."""
    if art.spec.arch == "lstm" or art.spec.linear:
        raise SimcarError(f"export-model covers the MLP ensembles (tdnn, bp, narx); an {art.spec.arch} model cannot "
                          "be exported yet, train --arch tdnn instead")
    onnx, helper, numpy_helper = _onnx()
    spec, norm, p = art.spec, art.normalisation, art.params
    f64 = onnx.TensorProto.DOUBLE

    def const(name: str, value: np.ndarray):
        return numpy_helper.from_array(np.ascontiguousarray(value), name)

    inits = [const("feature_mean", norm.feature_mean), const("feature_std", norm.feature_std),
             const("target_mean", np.array(norm.target_mean)), const("target_std", np.array(norm.target_std)),
             const("flat_shape", np.array([-1, spec.taps * spec.n_features], np.int64)),
             const("out_shape", np.array([-1], np.int64)),
             const("w1", p["w1"]), const("b1", p["b1"][:, None, :]), const("w2", p["w2"]),
             const("b2", p["b2"][:, None, :]), const("w3", p["w3"]), const("b3", p["b3"][:, None, :])]
    nodes = [helper.make_node("Sub", [INPUT, "feature_mean"], ["x_centred"]),
             helper.make_node("Div", ["x_centred", "feature_std"], ["x_norm"]),
             helper.make_node("Reshape", ["x_norm", "flat_shape"], ["x_flat"])]
    inputs = [helper.make_tensor_value_info(INPUT, f64, ["N", spec.taps, spec.n_features])]
    first = "x_flat"
    if spec.error_taps:
        inputs.append(helper.make_tensor_value_info(ERRORS, f64, ["N", spec.error_taps]))
        nodes += [helper.make_node("Sub", [ERRORS, "target_mean"], ["e_centred"]),
                  helper.make_node("Div", ["e_centred", "target_std"], ["e_norm"]),
                  helper.make_node("Concat", ["x_flat", "e_norm"], ["mlp_in"], axis=1)]
        first = "mlp_in"
    nodes += [helper.make_node("MatMul", [first, "w1"], ["z1"]),           # (E, N, 8)
              helper.make_node("Add", ["z1", "b1"], ["a1"]),
              helper.make_node("Tanh", ["a1"], ["h1"]),
              helper.make_node("MatMul", ["h1", "w2"], ["z2"]),            # (E, N, 6)
              helper.make_node("Add", ["z2", "b2"], ["a2"]),
              helper.make_node("Tanh", ["a2"], ["h2"]),
              helper.make_node("MatMul", ["h2", "w3"], ["z3"]),            # (E, N, 1)
              helper.make_node("Add", ["z3", "b3"], ["members"]),
              helper.make_node("ReduceMean", ["members"], ["mean_norm"], axes=[0], keepdims=0),
              helper.make_node("Reshape", ["mean_norm", "out_shape"], ["mean_flat"]),
              helper.make_node("Mul", ["mean_flat", "target_std"], ["scaled"]),
              helper.make_node("Add", ["scaled", "target_mean"], [OUTPUT])]
    graph = helper.make_graph(nodes, f"simcar_{spec.arch}_x{art.ensemble_size}", inputs,
                              [helper.make_tensor_value_info(OUTPUT, f64, ["N"])], initializer=inits)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", OPSET)], producer_name="simcar",
                              producer_version=__version__, doc_string=__doc__.split("\n")[0])
    helper.set_model_props(model, model_card(art))
    onnx.checker.check_model(model)
    return model


def model_card(art: ModelArtifact) -> dict[str, str]:
    """What a car's node needs to feed the graph, as ONNX metadata (strings)."""
    return {"features": json.dumps(list(art.features)), "taps": str(art.spec.taps),
            "error_taps": str(art.spec.error_taps), "horizon_ticks": str(art.horizon_ticks),
            "horizon_s": repr(art.horizon_ticks * art.sample_period_s), "sample_period_s": repr(art.sample_period_s),
            "arch": art.spec.arch, "ensemble": str(art.ensemble_size),
            "input_layout": f"{INPUT}: (N, taps, F) raw SI values (rad, m/s, N m, ...), oldest row first, "
                            "columns in `features` order; normalisation is inside the graph",
            "output": f"{OUTPUT}: (N,) predicted e(t + horizon) = nominal command - measured "
                      "steering-wheel angle, rad at the steering wheel"}


def export_onnx(model_dir: str | Path, out: str | Path, force: bool = False) -> tuple[ModelArtifact, Path]:
    """Write `model_dir` as an ONNX file (atomically); returns the artifact and the path."""
    out = Path(out)
    if out.exists() and not force:
        raise SimcarError(f"{out} already exists; pass --force to replace it or choose another --onnx")
    art = load_artifact(model_dir)
    blob = build_model(art).SerializeToString()
    atomic_write(out, lambda tmp: tmp.write_bytes(blob))
    return art, out


def log_feature_windows(art: ModelArtifact, logs: list[Log]) -> Windows:
    """Every window of every log (the model's features; NARX: past measured errors too), no targets."""
    span, taps, q = art.spec.span, art.spec.taps, art.spec.error_taps
    xs, es = [], []
    for log in logs:
        rows = np.arange(span - 1, len(log))
        data = np.stack([log.columns[f] for f in art.features], axis=1)
        xs.append(np.stack([data[rows - taps + 1 + j] for j in range(taps)], axis=1))
        err = steering_error(log) if q else np.zeros(len(log))
        es.append(np.stack([err[rows - q + 1 + j] for j in range(q)], axis=1) if q else np.zeros((len(rows), 0)))
    x, e = np.concatenate(xs), np.concatenate(es)
    n = len(x)
    return Windows(x, e, np.zeros(n), np.zeros(n, bool), np.zeros(n, np.int64), np.arange(n))


def session(path: str | Path):
    try:
        import onnxruntime as ort
    except ImportError:
        raise SimcarError("checking the ONNX model needs the 'onnx' extra: pip install 'simcar[onnx]'") from None
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = 1
    return ort.InferenceSession(str(path), opts, providers=["CPUExecutionProvider"])


def check_parity(art: ModelArtifact, onnx_path: str | Path, windows: Windows) -> dict[str, Any]:
    """onnxruntime vs the NumPy predictor on `windows`: max |difference| (rad) and one-window latency (s)."""
    sess = session(onnx_path)

    def feeds(w: Windows) -> dict[str, np.ndarray]:
        f = {INPUT: np.ascontiguousarray(w.x, np.float64)}
        if art.spec.error_taps:
            f[ERRORS] = np.ascontiguousarray(w.e_past, np.float64)
        return f
    got = sess.run([OUTPUT], feeds(windows))[0]
    want = predict_windows(art, windows)
    one = feeds(windows.subset(np.array([len(windows) // 2])))
    sess.run([OUTPUT], one)
    times = np.empty(LATENCY_CALLS)
    for i in range(LATENCY_CALLS):
        t0 = time.perf_counter()
        sess.run([OUTPUT], one)
        times[i] = time.perf_counter() - t0
    return {"windows": int(len(windows)), "max_abs_diff_rad": float(np.max(np.abs(got - want))),
            "max_abs_prediction_rad": float(np.max(np.abs(want))),
            "latency_median_s": float(np.median(times)), "latency_p99_s": float(np.quantile(times, 0.99))}


def main(args) -> int:
    logs = None
    if args.check:   # refuse unusable check logs before writing anything
        from simcar.learn.training_logs import common_period_s, load_logs
        art = load_artifact(args.model)
        logs = load_logs(args.check, art.features + (ERROR_COLUMNS if art.spec.error_taps else ()),
                         min_rows=art.spec.span)
        check_compatible(art, common_period_s(logs))
    art, out = export_onnx(args.model, args.onnx, args.force)
    result: dict[str, Any] = {"onnx": str(out), "bytes": out.stat().st_size, **model_card(art)}
    if logs is not None:
        result["check"] = check_parity(art, out, log_feature_windows(art, logs))
    if args.json:
        print(dumps(result, digits=None))
        return 0
    print(f"wrote {out} ({result['bytes']} bytes): {art.spec.arch} x{art.ensemble_size}, input {INPUT} "
          f"(N, {art.spec.taps}, {art.spec.n_features}) = {', '.join(art.features)}; output {OUTPUT}, "
          f"horizon {float(result['horizon_s']):g} s")
    if "check" in result:
        c = result["check"]
        print(f"onnxruntime vs NumPy on {c['windows']} windows: max |diff| {c['max_abs_diff_rad']:.2e} rad "
              f"(predictions up to {c['max_abs_prediction_rad']:.3f} rad); one window "
              f"{1e6 * c['latency_median_s']:.1f} us median, {1e6 * c['latency_p99_s']:.1f} us p99")
    return 0
