"""Regenerate the figures the docs embed (docs/figures/*.png) from the studies' results.

Run:  python docs/make_figures.py [--rerun]

Computes a study first when its results file is missing (or with ``--rerun``), then draws
each figure with the report's own plotting code (:mod:`sbtv.report.figures`), so a doc's
figure is the report's figure of the same results. tests/test_docs.py checks that every
image a doc references is in the repository.

- docs/architectures.md: ``architectures_{velocity,vehicle}_{speed}kph_mu{mu}.png``, the
  overlay of every architecture at one operating point (studies/architectures*.toml).
- docs/ymd.md: ``ymd_<case>_<kind>.png``, yaw-moment diagrams (studies/ymd*.toml).
"""

from __future__ import annotations

import argparse
import logging
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "docs" / "figures"
ARCHITECTURE_FIGURES = {
    "velocity": ("studies/architectures_velocity.toml", "results/architectures_velocity.h5",
                 [(50, 1.0), (100, 1.0), (50, 0.5)]),
    "vehicle": ("studies/architectures.toml", "results/architectures.h5",
                [(50, 1.0), (100, 1.0)]),
}
"""Frame -> (study, results file, the (speed km/h, mu) points docs/architectures.md shows)."""
YMD_FIGURES = {
    ("studies/ymd.toml", "results/ymd.h5"): ["sbw_100kph_mu1", "sbtv_100kph_mu1",
                                              "combined_100kph_mu1", "awd_tv_sbw_50kph_mu1"],
    ("studies/ymd_radius.toml", "results/ymd_radius.h5"): ["sbw_50kph_mu1"],
}
"""(study, results file) -> the case labels whose yaw-moment diagrams docs/ymd.md shows."""


def _results(study: str, path: str, rerun: bool) -> Path:
    res = ROOT / path
    if rerun or not res.is_file():
        subprocess.run([sys.executable, "-m", "sbtv.cli", "run", study, "--out", str(res),
                        "--overwrite", "--quiet"], cwd=ROOT, check=True)
    return res


def _mu_tag(mu: float) -> str:
    return f"{mu:g}".replace(".", "")


def architecture_figures(rerun: bool = False) -> list[Path]:
    """The architecture overlays of docs/architectures.md."""
    from sbtv.report.figures import overlay_figure
    from sbtv.report.page import Report
    from sbtv.store import open_results

    written = []
    for frame, (study, path, points) in ARCHITECTURE_FIGURES.items():
        res = open_results(_results(study, path, rerun))
        with tempfile.TemporaryDirectory() as tmp:
            rep = Report(Path(tmp))
            for speed, mu in points:
                cases = [c for c in res.cases.values() if c.attrs.get("kind") == "grid"
                         and c.attrs.get("speed_kph") == speed and c.attrs.get("mu") == mu]
                if not cases:
                    raise SystemExit(f"{path}: no case at {speed} km/h, mu {mu}")
                name = f"architectures_{frame}_{speed}kph_mu{_mu_tag(mu)}"
                overlay_figure(rep, cases, name, f"Modes and architectures at {speed} km/h, "
                               f"mu {mu:g} ({frame} frame)")
                OUT.mkdir(parents=True, exist_ok=True)
                shutil.copy(Path(tmp) / "figures" / f"{name}.png", OUT / f"{name}.png")
                written.append(OUT / f"{name}.png")
    return written


def ymd_figures(rerun: bool = False) -> list[Path]:
    """The yaw-moment diagrams of docs/ymd.md (``ymd_<label>_<kind>.png``), drawn by the
    report's own :func:`sbtv.report.ymd.diagram_figure`."""
    from sbtv.report.page import Report
    from sbtv.report.ymd import diagram_figure, diagrams_of
    from sbtv.store import open_results

    written = []
    for (study, path), labels in YMD_FIGURES.items():
        res = open_results(_results(study, path, rerun))
        by_label = {c.label: c for c in res.cases.values()}
        with tempfile.TemporaryDirectory() as tmp:
            rep = Report(Path(tmp))
            for label in labels:
                if label not in by_label:
                    raise SystemExit(f"{path}: no case {label}")
                case = by_label[label]
                for kind in diagrams_of(case):
                    name = f"ymd_{label}_{kind}"
                    diagram_figure(rep, case, kind, name)
                    OUT.mkdir(parents=True, exist_ok=True)
                    shutil.copy(Path(tmp) / "figures" / f"{name}.png", OUT / f"{name}.png")
                    written.append(OUT / f"{name}.png")
    return written


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rerun", action="store_true", help="recompute the studies first")
    a = ap.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    for p in architecture_figures(a.rerun) + ymd_figures(a.rerun):
        logging.info("wrote %s", p.relative_to(ROOT))


if __name__ == "__main__":
    main()
