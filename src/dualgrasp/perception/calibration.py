"""Eq. 2 calibration: Eq. 1 samples at known depths for every calibrated mode, and the fit that
``calibrate_depth`` writes as depth_model.yaml (pure: no rospy).

- :func:`calibration_configs`: one PipelineConfig per calibrated mode from perception.yaml.
- :class:`CalibrationCollector`: the samples at one known depth.
- :func:`calibration_points`, :func:`truth_ray_points`: what the fit takes.
- :func:`fit_calibration`: Eq. 2 per mode (+ the improved mode's ray correction) as one mapping.
- :func:`write_calibration` (atomic), :func:`plot_calibration`, :func:`calibration_summary`.

Units: metres (depths), pixels (ray correction).
"""
from __future__ import annotations

from dataclasses import replace
from typing import Dict, List, Mapping, Optional, Sequence, Tuple

import numpy as np

from dualgrasp.errors import ConfigError
from dualgrasp.perception.camera import CameraModel, fit_ray_correction
from dualgrasp.perception.depth import DepthModel, write_depth_model_file
from dualgrasp.perception.detection import Frame
from dualgrasp.perception.localizer import Localizer, PipelineConfig


# ---------------------------------------------------------------------------- Eq. 2 calibration
#: Modes whose Eq. 1 sample a calibration measures (raw has no Eq. 2).
CALIBRATED_MODES = ("paper", "improved")
#: Eq. 2 order of the paper's mode: its cubic.
PAPER_ORDER = 3

#: First lines of a depth model file written by calibrate_depth.
MODEL_FILE_HEADER = ("# Depth model of paper Eq. 2 written by calibrate_depth: d = p1*S^3 + p2*S^2 + p3*S + p4.\n"
                     "# Top level: the improved mode's model (sample_mode); per_mode: one model per pipeline mode.\n")


def calibration_configs(settings, n_frames: Optional[int] = None) -> Dict[str, PipelineConfig]:
    """mode -> PipelineConfig for every calibrated mode, from perception settings
    (:class:`~dualgrasp.perception.settings.PerceptionSettings`); ``n_frames`` overrides
    ``depth.n_frames``. A calibration needs no pair: one marker per frame is enough."""
    return {mode: settings.pipeline_config(mode=mode, n_frames=n_frames, min_markers=1) for mode in CALIBRATED_MODES}


class CalibrationCollector:
    """Eq. 1 samples at one known depth, for every calibrated mode at once.

    Feed the frames seen while the table is at one height (:meth:`add_frame`); when each mode's
    Localizer has n valid frames, :attr:`done` is True and :attr:`samples` holds
    mode -> {marker id: sample mean S_a [m]}. Each mode measures S_a its own way (paper: PnP of
    raw corners, plain mean; improved: undistorted corners, robust mean), so each gets its own
    Eq. 2 (see :func:`fit_calibration`).
    """

    def __init__(self, configs: Mapping[str, PipelineConfig]):
        wide = DepthModel.identity(valid_range=(0.01, 10.0), note="calibration: no Eq. 2 yet")
        self._localizers = {mode: Localizer(replace(cfg, position_window=1), wide) for mode, cfg in configs.items()}
        self.samples: Dict[str, Dict[int, float]] = {}
        self.stds: Dict[str, Dict[int, float]] = {}
        self._centres: Dict[int, List[np.ndarray]] = {}
        self.camera: Optional[CameraModel] = None

    @property
    def centres(self) -> Dict[int, np.ndarray]:
        """marker id -> mean undistorted centre [px] over the frames seen (for ray correction)."""
        return {i: np.mean(c, axis=0) for i, c in self._centres.items()}

    @property
    def done(self) -> bool:
        return all(loc.depth is not None for loc in self._localizers.values())

    def counts(self) -> Dict[str, int]:
        """mode -> valid frames collected so far (n when that mode is done)."""
        return {m: (loc.depth.frames if loc.depth is not None else loc.acquisition_count)
                for m, loc in self._localizers.items()}

    def add_frame(self, frame: Frame, per_mode: Optional[Mapping[str, Frame]] = None) -> None:
        """One image's markers. ``per_mode``: mode -> the same image's markers seen through that
        mode's own intrinsics (the improved mode with a hand camera calibration file, which it
        will run with: Eq. 2 must be fitted on the PnP depth it will correct); ``frame`` serves
        the modes not in it. The ray correction (an improved-mode correction) is measured in the
        improved mode's frame."""
        ray_frame = (per_mode or {}).get("improved", frame)
        if not self.done:
            self.camera = ray_frame.camera
            for m in ray_frame.markers:
                self._centres.setdefault(m.id, []).append(np.asarray(m.center_undistorted, float))
        for mode, loc in self._localizers.items():
            if loc.depth is None:
                loc.add_frame((per_mode or {}).get(mode, frame), None)
                if loc.depth is not None:
                    self.samples[mode] = {i: m.sample for i, m in loc.depth.markers.items()}
                    self.stds[mode] = {i: m.std for i, m in loc.depth.markers.items()}


def fit_calibration(points: Mapping[str, Sequence[Tuple[float, float]]], orders: Mapping[str, object],
                    primary: str = "improved", max_residual: Optional[float] = None, note: str = "",
                    ray_points=None, camera: Optional[CameraModel] = None) -> dict:
    """Eq. 2 per mode from (sample mean S_a, true depth) pairs, as one depth_model.yaml mapping.

    Args:
        points: mode -> [(S_a [m], true depth [m])] (one pair per marker and table height).
        orders: mode -> 3 (the paper's cubic) | 'cv' | 0..2.
        primary: the mode whose model is also written at the top level (what
            DepthModel.load reads).
        max_residual: refuse a fit whose residual RMS exceeds this [m].
        note: provenance stored in every model.
        ray_points: optional [(undistorted centre (2,) [px], true centre in the camera frame
            (3,) [m])] from scenes with known marker positions: adds the improved mode's
            ``ray_correction`` (:func:`fit_ray_correction`, needs ``camera``).
    Returns:
        the mapping: the primary model's keys, ``sample_mode``, and ``per_mode: {mode: model}``.
    Raises:
        ValueError: fewer than 5 distinct depths, or a residual RMS above ``max_residual``
            (the message says which mode and by how much).
    """
    from dualgrasp.perception.depth import fit_depth_model

    if primary not in points:
        raise ValueError(f"primary mode {primary!r} has no calibration points")
    per_mode = {}
    for mode, pairs in points.items():
        pairs = list(pairs)
        if not pairs:
            raise ValueError(f"mode {mode}: no calibration samples")
        S = [p[0] for p in pairs]
        d = [p[1] for p in pairs]
        model = fit_depth_model(S, d, order=orders.get(mode, 3), note=f"{note} (sample mode {mode})".strip())
        if max_residual is not None and model.residual_rms > max_residual:
            raise ValueError(
                f"mode {mode}: Eq. 2 residual RMS {model.residual_rms * 1000:.2f} mm exceeds the allowed "
                f"{max_residual * 1000:.2f} mm (wrong true depths, a moved table, or bad detections?)")
        per_mode[mode] = model.to_dict()
    if ray_points:
        if camera is None:
            raise ValueError("ray_points need the nominal camera")
        rc = fit_ray_correction([p[0] for p in ray_points], [p[1] for p in ray_points], camera)
        if "improved" in per_mode:
            per_mode["improved"]["ray_correction"] = rc.to_dict()
    import copy

    out = copy.deepcopy(per_mode[primary])  # a copy: shared lists would become YAML aliases
    out["sample_mode"] = primary
    out["per_mode"] = per_mode
    return out


def calibration_points(collected: Sequence[Tuple[float, "CalibrationCollector"]]
                       ) -> Dict[str, List[Tuple[float, float]]]:
    """mode -> [(S_a [m], true depth [m])], one pair per marker and table height, from
    [(true depth, its collector)]."""
    return {mode: [(S, depth) for depth, c in collected for S in c.samples[mode].values()]
            for mode in CALIBRATED_MODES}


def truth_ray_points(truth: Mapping, collector: "CalibrationCollector", source: str = "") -> list:
    """[(mean undistorted centre (2,) [px], true centre in the camera frame (3,) [m])] for the
    markers of ``collector`` whose position a truth file (make_scene_bag's BAG.truth.yaml:
    ``markers: [{id, pose_camera: {position}}]``) gives.

    Raises:
        ConfigError: the truth mapping lacks marker positions.
    """
    try:
        positions = {int(m["id"]): m["pose_camera"]["position"] for m in truth["markers"]}
    except (KeyError, TypeError, ValueError) as exc:
        raise ConfigError(f"cannot read marker positions: {type(exc).__name__}: {exc}", source=source,
                          key="markers") from None
    return [(centre, positions[i]) for i, centre in collector.centres.items() if i in positions]


def write_calibration(path, result: Mapping) -> None:
    """Write :func:`fit_calibration`'s mapping as a depth model file, atomically (the localizer
    re-reads its model at each acquisition and must never see half a file)."""
    write_depth_model_file(path, result, header=MODEL_FILE_HEADER)


def calibration_summary(result: Mapping) -> List[str]:
    """One line per mode (order, residual RMS, depths, valid range), and the ray correction."""
    lines = []
    for mode in CALIBRATED_MODES:
        m = result["per_mode"][mode]
        lines.append(f"{mode}: order {m['order']}, residual rms {m['residual_rms'] * 1000:.3f} mm "
                     f"over {m['n_depths']} depths, valid range {m['valid_range']}")
    if "ray_correction" in result["per_mode"]["improved"]:
        lines.append(f"improved-mode ray correction {result['per_mode']['improved']['ray_correction']}")
    return lines


def plot_calibration(points: Mapping[str, Sequence[Tuple[float, float]]], result: Mapping, path) -> None:
    """A PNG at ``path``: per mode the samples, the fitted Eq. 2 and the residuals [mm]."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, ax_res) = plt.subplots(2, 1, figsize=(7, 7), sharex=True)
    for mode, colour in (("paper", "tab:orange"), ("improved", "tab:blue")):
        pairs = np.array(points[mode])
        model = DepthModel.from_dict(result["per_mode"][mode])
        ax.plot(pairs[:, 0], pairs[:, 1], "o", color=colour, label=f"{mode} samples")
        S = np.linspace(pairs[:, 0].min(), pairs[:, 0].max(), 100)
        ax.plot(S, np.polyval(model.coefficients, S), "-", color=colour,
                label=f"{mode} fit (order {model.order}, rms {model.residual_rms * 1000:.2f} mm)")
        ax_res.plot(pairs[:, 0], 1000 * (pairs[:, 1] - np.polyval(model.coefficients, pairs[:, 0])), "o",
                    color=colour, label=mode)
    lim = [min(p[0] for m in points.values() for p in m), max(p[0] for m in points.values() for p in m)]
    ax.plot(lim, lim, "k:", label="identity")
    ax.set_ylabel("true depth d [m]")
    ax.set_title("Eq. 2: depth model d = f_d(S_a)")
    ax.legend(fontsize=8)
    ax_res.axhline(0.0, color="k", lw=0.5)
    ax_res.set_xlabel("sample mean S_a (PnP Z) [m]")
    ax_res.set_ylabel("residual d - f_d(S_a) [mm]")
    ax_res.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
