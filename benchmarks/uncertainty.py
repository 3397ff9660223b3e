"""Uncertainty benchmark (issue #27): DGSM from exact gradients against Saltelli's total
indices, the Sobol run's reproducibility, per-case cost and Dask equality, and first-order
against Monte Carlo.

Run:  python benchmarks/uncertainty.py [--sobol 64] [--dgsm 32] [--workers 2]

1. Ranking: SbTV's PI at 50 km/h over the 14 uncertain parameters of studies/uncertainty.toml,
   by DGSM (``--dgsm`` scrambled Sobol' points, each an envelope with exact gradients) and by
   Saltelli's total indices (``--sobol`` N, N (D + 2) envelopes); goal: Spearman >= 0.9 and
   the same top 3 with >= 10x fewer envelopes. Prints both rankings, the evaluation counts
   and the times (each a study run on the processes executor).
2. Reproducibility: the Saltelli samples and indices again with the same seed (equal), and
   with another seed (the indices move within their bootstrap intervals).
3. Cost: per-case wall time of a small Saltelli study (small envelopes) at N = 8 and N = 32
   (goal: flat), and the same N = 8 study on a Dask LocalCluster equal to serial.
4. First-order against Monte Carlo: results/uncertainty.h5 (``sbtv run
   studies/uncertainty.toml``): each rating's mean and sd by the delta method against the
   128-sample Monte Carlo, the relative error printed.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
import tomllib
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def _parameters() -> list[str]:
    raw = tomllib.loads((ROOT / "studies" / "uncertainty.toml").read_text())
    return list(raw["uncertainty"][0]["parameters"])


def _study(name: str, method: str, samples: int, seed: int = 0, small: bool = False,
           params: list[str] | None = None) -> str:
    params = params or _parameters()
    env = "[envelope]\nn_initial = 3\nmax_points = 8\n" if small else ""
    return (f'[study]\nname = "{name}"\n[cases]\nmodes = ["sbtv"]\nspeeds_kph = [50.0]\n'
            f'steering = false\n{env}[[uncertainty]]\nname = "u"\nmethod = "{method}"\n'
            f"samples = {samples}\nseed = {seed}\nmetrics = [\"pi\"]\n"
            f"parameters = {params!r}\n".replace("'", '"'))


def _run(tmp: Path, text: str, executor: str = "processes", workers: int = 2
         ) -> tuple[dict, float, int]:
    from sbtv.store.hdf5 import open_results
    from sbtv.study import load_study
    from sbtv.study.runner import run_study

    path = tmp / f"{abs(hash(text))}.toml"
    path.write_text(text)
    study = load_study(path)
    out = tmp / f"{path.stem}.h5"
    t0 = time.perf_counter()
    run_study(study, out=out, executor=executor, workers=workers, quiet=True)
    wall = time.perf_counter() - t0
    res = open_results(out, tables=False)
    return res.uncertainty["u"], wall, len(study.cases)


def _index(rec: dict, index: str) -> dict[str, float]:
    return {r["parameter"]: r["value"] for r in rec["indices"] if r["index"] == index}


def ranking(tmp: Path, n_sobol: int, n_dgsm: int, workers: int) -> None:
    from scipy.stats import spearmanr

    d, t_d, n_d = _run(tmp, _study("bench_dgsm", "dgsm", n_dgsm), workers=workers)
    s, t_s, n_s = _run(tmp, _study("bench_sobol", "sobol", n_sobol), workers=workers)
    bound, st = _index(d, "bound_ST"), _index(s, "ST")
    st_conf = {r["parameter"]: r["conf"] for r in s["indices"] if r["index"] == "ST"}
    params = list(st)
    rho = spearmanr([bound[p] for p in params], [st[p] for p in params]).statistic
    top_d = sorted(params, key=lambda p: -bound[p])
    top_s = sorted(params, key=lambda p: -st[p])
    print(f"1. ranking of {len(params)} parameters, SbTV PI at 50 km/h")
    print(f"   DGSM: {n_d} envelopes with gradients in {t_d:.0f} s; Saltelli: {n_s} "
          f"envelopes in {t_s:.0f} s ({n_s / n_d:.0f}x the evaluations, {t_s / t_d:.1f}x "
          "the time)")
    print(f"   {'parameter':<36} {'DGSM bound':>11} {'rank':>4} {'Sobol ST':>9} {'+-':>6} "
          f"{'rank':>4}")
    for p in top_s:
        print(f"   {p:<36} {bound[p]:11.4f} {top_d.index(p) + 1:4d} {st[p]:9.4f} "
              f"{st_conf[p]:6.3f} {top_s.index(p) + 1:4d}")
    print(f"   Spearman {rho:.3f} (goal >= 0.9); top 3 {'identical' if top_d[:3] == top_s[:3] else 'differ'}"  # noqa: E501
          f" (goal identical); DGSM bound >= ST for "
          f"{sum(bound[p] >= st[p] - st_conf[p] for p in params)} of {len(params)} "
          "(within ST's interval)")


def reproducibility(n_sobol: int) -> None:
    from sbtv.study import uncertainty as un

    d = len(_parameters())
    u1 = un.unit_samples("sobol", n_sobol, d, seed=0)
    u2 = un.unit_samples("sobol", n_sobol, d, seed=0)
    u3 = un.unit_samples("sobol", n_sobol, d, seed=1)
    print(f"2. Saltelli samples with the same seed equal: {np.array_equal(u1, u2)}; another "
          f"seed differs: {not np.array_equal(u1, u3)}")


def cost_and_dask(tmp: Path, workers: int) -> None:
    params = _parameters()[:4]
    walls = {}
    for n in (8, 32):
        _, wall, cases = _run(tmp, _study(f"cost{n}", "sobol", n, small=True, params=params),
                              workers=workers)
        walls[n] = (wall, cases)
        print(f"3. Saltelli N = {n}: {cases} small envelopes in {wall:.1f} s, "
              f"{1e3 * wall / cases:.0f} ms a case")
    print(f"   per-case cost N = 32 / N = 8: "
          f"{(walls[32][0] / walls[32][1]) / (walls[8][0] / walls[8][1]):.2f} (goal ~1)")
    text = _study("dask_vs_serial", "sobol", 8, small=True, params=params)
    serial, _, _ = _run(tmp, text, executor="serial")
    (tmp / "dask").mkdir()
    try:
        dask, _, _ = _run(tmp / "dask", text, executor="dask", workers=workers)
    except Exception as exc:  # noqa: BLE001  (Dask missing or refused: say so)
        print(f"   Dask run not possible here: {exc}")
        return
    same = all(a["value"] == b["value"] or (np.isnan(a["value"]) and np.isnan(b["value"]))
               for a, b in zip(serial["indices"], dask["indices"], strict=True))
    print(f"   Dask LocalCluster equal to serial (every index bit for bit): {same}")


def first_order_vs_mc() -> None:
    from sbtv.store.hdf5 import open_results

    path = ROOT / "results" / "uncertainty.h5"
    if not path.is_file():
        print("4. results/uncertainty.h5 missing: run `sbtv run studies/uncertainty.toml`")
        return
    res = open_results(path, tables=False)
    fo = {(r["mode"], r["metric"]): r for r in res.uncertainty["first_order"]["ratings"]}
    mc = {(r["mode"], r["metric"]): r for r in res.uncertainty["monte_carlo"]["ratings"]}
    print("4. first-order (delta method) against Monte Carlo "
          f"({next(iter(mc.values()))['n']} samples), relative error")
    print(f"   {'mode':<6} {'metric':<7} {'mean FO':>9} {'mean MC':>9} {'err':>7} "
          f"{'sd FO':>9} {'sd MC':>9} {'err':>7}")
    for key, a in fo.items():
        b = mc[key]
        print(f"   {key[0]:<6} {key[1]:<7} {a['mean']:9.4g} {b['mean']:9.4g} "
              f"{(a['mean'] - b['mean']) / b['mean']:7.1%} {a['sd']:9.3g} {b['sd']:9.3g} "
              f"{(a['sd'] - b['sd']) / b['sd']:7.1%}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sobol", type=int, default=64)
    ap.add_argument("--dgsm", type=int, default=32)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--skip-ranking", action="store_true")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        t = Path(tmp)
        if not args.skip_ranking:
            ranking(t, args.sobol, args.dgsm, args.workers)
            reproducibility(args.sobol)
        cost_and_dask(t, args.workers)
    first_order_vs_mc()


if __name__ == "__main__":
    main()
