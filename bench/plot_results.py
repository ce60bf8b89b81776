#!/usr/bin/env python3
"""Plots and the report of a btf-bench run.

    plot_results.py OUT/results.json --markdown docs/RESULTS.md --plots docs/results/plots

Reads what btf-bench wrote (results.json: the run's device, commit and date, every row with its
settings and per-level numbers, the datasets, the rows not run and why) and writes PNG plots
(matplotlib, Agg) and one Markdown report whose every number comes from that file, except the
thesis's, which are quoted from ../shared/reference/btf-srbf-thesis.txt chapter 4 below (THESIS).
Without matplotlib the report is still written, saying that the plots are missing.
"""

import argparse
import json
import math
import os
import sys
from collections import OrderedDict, defaultdict

try:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    HAVE_MPL = True
except ImportError:  # the report without pictures
    HAVE_MPL = False

# The thesis's numbers (chapter 4), quoted.
THESIS = {
    # Figures 4.4 and 4.6 captions: the RMS of two reconstructed images (one direction pair each),
    # J = 20, K = 3, with the mipmap and smoothness terms.
    "figure_rms": {
        "corduroy": {"optimal": [0.049926, 0.047594], "halfway": [0.057197, 0.04814], "figure": "4.4"},
        "impalla": {"optimal": [0.060246, 0.064558], "halfway": [0.063839, 0.081254], "figure": "4.6"},
        "ceiling": {"optimal": [0.029616, 0.040331], "halfway": [0.032102, 0.042219], "figure": "4.5"},
    },
    # Table 4.1: elapsed time of the fit, J = 20, K = 3, 256x256, down to the given mip level.
    "times": [
        ("corduroy", "halfway", "20 h 25 min 6 s", 73506, 1),
        ("corduroy", "optimal", "29 h 30 min 55 s", 106255, 1),
        ("wool", "halfway", "10 h 6 min 24 s", 36384, 1),
        ("wool", "optimal", "16 h 3 min 29 s", 57809, 1),
        ("ceiling", "halfway", "13 h 12 min 5 s", 47525, 0),
        ("ceiling", "optimal", "20 h 42 min 23 s", 74543, 0),
        ("impalla", "halfway", "12 h 3 min 54 s", 43434, 1),
        ("impalla", "optimal", "17 h 44 min 0.7 s", 63841, 1),
    ],
    # Table 4.2 (the Bonn data as JPEG) and table 4.3 (the model, doubles).
    "data_sizes": {"corduroy": "327 MB", "wool": "346 MB", "ceiling": "2.05 GB", "impalla": "314 MB"},
    "model_sizes": [(20, 3, 1, 52.1), (10, 3, 1, 26.1), (20, 3, 0, 204.0), (10, 3, 0, 104.0)],
}

MATERIALS = ("corduroy", "impalla", "wool")


def fmt(x, digits=4):
    if x is None:
        return "–"
    if isinstance(x, str):
        return x
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, int):
        return str(x)
    if not math.isfinite(x):
        return str(x)
    if x == 0:
        return "0"
    if abs(x) >= 1000:
        return f"{x:,.0f}"
    if abs(x) >= 100:
        return f"{x:.1f}"
    if abs(x) >= 1:
        return f"{x:.2f}"
    return f"{x:.{digits}f}" if abs(x) >= 10 ** -digits else f"{x:.2e}"


def ratio(a, b):
    return a / b if a and b else None


def table(header, rows):
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for r in rows:
        out.append("| " + " | ".join(fmt(c) for c in r) + " |")
    return "\n".join(out) + "\n"


def comparable(x):
    """Scored on every pair (not a scene's subset of them)."""
    st = x.get("settings", {})
    return st.get("max_light_angle", 90) >= 90 and st.get("max_view_angle", 90) >= 90


def regularised(x):
    """Keeps the mipmap term (parameters that follow their parents across levels); the smoothness
    term is off by default (the viewer filters the model's colours, not its parameters)."""
    st = x.get("settings", {})
    return st.get("c_mip", 1e-5) > 0


# Differences within these are ties: the same fit timed twice differs by up to ~10% in CPU time on the
# shared machine (the 'no pruning' variant is the default's fit), and 0.5% in RMS is below what the
# settings' order of work changes.
COST_TIE, ERROR_TIE = 0.10, 0.005


def dominates(y, x, key, cost):
    """y is no worse than x in error and cost (within the ties) and better in one beyond its tie."""
    no_worse = y[key] <= x[key] * (1 + ERROR_TIE) and y[cost] <= x[cost] * (1 + COST_TIE)
    better = y[key] < x[key] * (1 - ERROR_TIE) or y[cost] < x[cost] * (1 - COST_TIE)
    return no_worse and better


def pareto(lst, like_for_like=False, mark=True):
    """The front of one dataset's variants: (error key, cost key, the ranked rows, the front). Ranked: the
    variants scored on every pair; like_for_like: of those, the ones that keep the regularisation too.
    mark: sets x["_front"]."""
    key = "holdout_rms" if all(x.get("holdout_rms") for x in lst) else "rms"
    cost = "cpu_seconds" if all(x.get("cpu_seconds") for x in lst) else "seconds"
    ranked = [x for x in lst if comparable(x) and (regularised(x) or not like_for_like)]
    front = []
    for x in lst:
        dominated = x not in ranked or any(y is not x and dominates(y, x, key, cost) for y in ranked)
        if mark:
            x["_front"] = not dominated
        if not dominated:
            front.append(x)
    return key, cost, ranked, front


def finite(x):
    return isinstance(x, (int, float)) and math.isfinite(x)


class Report:
    def __init__(self, results, md_path, plots_dir):
        self.r = results
        self.md_dir = os.path.dirname(os.path.abspath(md_path))
        self.plots_dir = plots_dir
        self.lines = []
        self.images = []
        self.rows = [x for x in results["rows"] if not x.get("error")]
        self.errors = [x for x in results["rows"] if x.get("error")]
        self.datasets = {d["name"]: d for d in results.get("datasets", [])}
        self.groups = OrderedDict()
        for x in results["rows"]:
            self.groups.setdefault(x["group"], []).append(x)
        self.matrix = results.get("matrix_definition", {})

    def add(self, text=""):
        self.lines.append(text)

    def srbf(self, group=None, **where):
        out = []
        for x in self.rows:
            if x.get("method") != "srbf" or (group and x["group"] != group):
                continue
            if all(x.get(k) == v for k, v in where.items()):
                out.append(x)
        return out

    def image(self, fig, name, caption):
        if not HAVE_MPL:
            return
        os.makedirs(self.plots_dir, exist_ok=True)
        path = os.path.join(self.plots_dir, name)
        fig.tight_layout()
        fig.savefig(path, dpi=90)
        plt.close(fig)
        self.images.append(path)
        rel = os.path.relpath(path, self.md_dir)
        self.add(f"![{caption}]({rel})")
        self.add()

    # ---- sections ----

    def header(self):
        r = self.r
        self.add(f"# Benchmark results: matrix `{r['matrix']}`")
        self.add()
        self.add(
            "Generated by `bench/plot_results.py` from the run's `results.json` (beside it: `results.csv`, one line per "
            "fit or baseline, and `levels.csv`, one line per fitted level; every line carries the device, commit, date, "
            "dataset and settings). Do not edit by hand: rerun the matrix."
        )
        self.add()
        self.add(table(
            ["", ""],
            [
                ["matrix", f"`{r['matrix']}` ({os.path.relpath(r.get('matrix_file', ''), self.md_dir) if r.get('matrix_file') else ''})"],
                ["device", r.get("device", "?")],
                ["host", f"{r.get('host', '?')}: {r.get('cpu', '?')}, {r.get('cores', '?')} cores (shared with other work)"],
                ["commit", ", ".join(sorted({x.get("commit", "?") for x in r["rows"]})) + " (of the rows; the run's last start: "
                 + r.get("commit", "?") + ")"],
                ["date (UTC)", r.get("date", "?")],
                ["wall time of the run", (f"{r.get('wall_seconds', 0) / 60:.1f} min" if r.get("wall_seconds", 0) >= 60 else
                                          f"{r.get('wall_seconds', 0):.1f} s") + ("" if r.get("complete") else " (incomplete)")],
                ["rows", f"{len(r['rows'])} ({len(self.errors)} with errors, {len(r.get('not_run', []))} planned rows not run)"],
                ["held-out pairs", f"a random share of the direction pairs (the settings' holdout; seed {r.get('holdout_seed', '?')}), "
                 "never seen by any fit" if any(x.get("holdout_pairs") for x in self.rows) else "none"],
            ],
        ))
        if r.get("description"):
            self.add(r["description"])
            self.add()
        self.add(
            "Reproduce: `cmake --build build --target btf-bench && ./build/bench/btf-bench --matrix "
            f"{r['matrix']} --out OUT` (add `--markdown docs/RESULTS.md --plots docs/results/plots` to regenerate this "
            "file). RMS is over texels, direction pairs and RGB of the stored values (8-bit data / 255), at the finest "
            "fitted level unless a column says otherwise; training RMS is the fitter's, held-out RMS the model's "
            "evaluated in double on the CPU at the held-out pairs. Times are wall-clock seconds of `fit_store` "
            "on this shared machine: compare ratios within one run."
        )
        self.add()

    def headline(self):
        self.add("## Headline figures")
        self.add()
        items = []
        # optimal vs halfway on the real materials
        for group in ("real", "real-reduced"):
            pairs = self.reparam_pairs(group)
            if not pairs:
                continue
            gains = []
            for ds, opt, half in pairs:
                if opt["lobes"] == 20 and opt["modes"] == 3:
                    gains.append((ds, 1 - opt["rms"] / half["rms"], 1 - opt["holdout_rms"] / half["holdout_rms"] if half.get("holdout_rms") else None))
            if gains:
                txt = ", ".join(f"{ds} {g * 100:.1f}% (held-out {fmt(h * 100 if h is not None else None, 1)}%)" for ds, g, h in gains)
                met = all(g >= 0.10 for _, g, _ in gains)
                items.append(f"Optimal against halfway, J = 20, K = 3, {self.group_title_short(group)}: optimal's RMS is lower by {txt}. "
                             f"Goal (at least 10% lower on real materials): **{'met' if met else 'not met'}**.")
        jk = self.reparam_pairs("real-jk") + [p for p in self.reparam_pairs("real")]
        if len(jk) > 6:
            gains = [1 - o["rms"] / h["rms"] for _, o, h in jk]
            k3 = [1 - o["rms"] / h["rms"] for _, o, h in jk if o["modes"] == 3]
            k1 = [1 - o["rms"] / h["rms"] for _, o, h in jk if o["modes"] == 1]
            items.append(f"Over all {len(jk)} (material, J, K) pairs of the windows: optimal lower by {min(gains) * 100:.1f}% to "
                         f"{max(gains) * 100:.1f}% (median {sorted(gains)[len(gains) // 2] * 100:.1f}%); K = 3 only: "
                         f"{fmt(min(k3) * 100 if k3 else None, 1)}% to {fmt(max(k3) * 100 if k3 else None, 1)}%; K = 1 (halfway = h alone): "
                         f"{fmt(min(k1) * 100 if k1 else None, 1)}% to {fmt(max(k1) * 100 if k1 else None, 1)}%.")
        # baselines
        wins = defaultdict(list)
        for x in self.rows:
            if x.get("method") != "srbf" or x.get("reparam") != "optimal" or x.get("lobes") != 20 or x.get("modes") != 3:
                continue
            b = self.baselines_of(x)
            if "svd" in b and "pca-view" in b and x.get("holdout_rms"):
                wins[x["dataset_kind"]].append((x["dataset"], x["holdout_rms"], b["svd"]["holdout_rms"], b["pca-view"]["holdout_rms"]))
        for kind, lst in wins.items():
            n = sum(1 for _, s, v, p in lst if s < v and s < p)
            detail = "; ".join(f"{d}: {fmt(s)} / {fmt(v)} / {fmt(p)}" for d, s, v, p in lst)
            items.append(f"Held-out RMS at equal size, SRBF (J = 20, K = 3, optimal) / truncated SVD / per-view PCA, {kind} data: "
                         f"SRBF beats both on {n} of {len(lst)} ({detail}).")
        # the front
        for g in self.r.get("groups", []):
            if g.get("report") != "pareto":
                continue
            by_ds = OrderedDict()
            for x in self.srbf(g["name"]):
                by_ds.setdefault(x["dataset"], []).append(x)
            for ds, lst in by_ds.items():
                d = [x for x in lst if x["variant"] == "default"]
                if not d:
                    continue
                texts = []
                for like in (False, True):
                    key, cost, ranked, front = pareto(lst, like_for_like=like, mark=False)
                    on = d[0] in front
                    better = [x["variant"] for x in ranked if x is not d[0] and dominates(x, d[0], key, cost)]
                    texts.append(f"{'among the variants that keep the regularisation' if like else 'among all variants scored on every pair'}"
                                 f" the default is {'on' if on else '**not** on'} the front (front: "
                                 f"{', '.join(x['variant'] for x in sorted(front, key=lambda x: x[cost]))}"
                                 + (f"; dominating the default: {', '.join(better)}" if better else "") + ")")
                items.append(f"Run time against error ({'CPU' if cost == 'cpu_seconds' else 'wall'} time against "
                             f"{key.replace('_', ' ')}), {ds}: " + "; ".join(texts) + ".")
        # stress
        stress = self.srbf("stress")
        if stress:
            bad = [x["dataset"] for x in stress if x.get("nonfinite") or not finite(x.get("rms")) or not finite(x.get("holdout_rms"))]
            errs = [x["dataset"] for x in self.errors if x["group"] == "stress"]
            items.append(f"Stress: {len(stress)} pathological datasets fitted, "
                         f"{'none' if not bad else ', '.join(bad)} with a non-finite number, "
                         f"{'no' if not errs else len(errs)} errors.")
        # time
        timed = [x for x in self.srbf(None, reparam="optimal", lobes=20, modes=3) if x["dataset"].endswith("crop32")
                 and x["variant"] == "default"]
        timed.sort(key=lambda x: (x.get("cpu_seconds") is None, x["seconds"]))
        for x in timed[:1]:
            items.append(f"Time: the {x['dataset']} window (32x32, 6561 pairs, J = 20, K = 3, optimal, all 6 levels) took "
                         f"{fmt(x['seconds'])} s wall" + (f", {fmt(x['cpu_seconds'])} s CPU" if x.get("cpu_seconds") else "") +
                         f" ({fmt(x['seconds_finest'])} s at level 0); 64 such tiles make a 256x256 level 0, "
                         f"about {fmt(64 * x['seconds_finest'] / 60, 1)} min by extrapolation (the measured full-size fit: "
                         "docs/MEASUREMENTS.md, 25.8 min to level 0, 6.3 min to level 1, on the idle machine). The same fit "
                         f"took between {fmt(min(y['seconds'] for y in timed if y['dataset'] == x['dataset']))} and "
                         f"{fmt(max(y['seconds'] for y in timed if y['dataset'] == x['dataset']))} s wall in this run's groups.")
        sc = self.srbf("scaling-texels")
        if len(sc) >= 2:
            sc = sorted(sc, key=lambda x: x["width"] * x["height"])
            a, b = sc[0], sc[-1]
            c = "cpu_seconds" if a.get("cpu_seconds") and b.get("cpu_seconds") else "seconds"
            slope = math.log(b[c] / a[c]) / math.log(b["width"] * b["height"] / (a["width"] * a["height"]))
            items.append(f"Scaling: fit {'CPU' if c == 'cpu_seconds' else 'wall'} time grows as texels^{slope:.2f} from "
                         f"{a['width']}x{a['height']} to {b['width']}x{b['height']} ({fmt(a[c])} s to {fmt(b[c])} s); peak resident "
                         f"memory {fmt(a.get('peak_rss_mib'))} to {fmt(b.get('peak_rss_mib'))} MiB (growth during the fit "
                         f"{fmt(a.get('rss_growth_mib'))} to {fmt(b.get('rss_growth_mib'))} MiB).")
        for it in items:
            self.add(f"- {it}")
        self.add()

    def group_title_short(self, group):
        return {"real": "32x32 windows at full resolution", "real-reduced": "whole textures box-filtered to 32x32"}.get(group, group)

    def reparam_pairs(self, group):
        out = []
        opts = self.srbf(group, reparam="optimal")
        for o in opts:
            for h in self.srbf(group, reparam="halfway"):
                if h["dataset"] == o["dataset"] and h["lobes"] == o["lobes"] and h["modes"] == o["modes"] and h["variant"] == o["variant"]:
                    out.append((o["dataset"], o, h))
        return out

    def baselines_of(self, x):
        out = {}
        for y in self.rows:
            if y.get("of") == x["key"]:
                out[y["method"]] = y
        for y in self.rows:
            if y.get("method") == "interp" and y["dataset"] == x["dataset"] and y.get("training_pairs") == x.get("training_pairs"):
                out["interp"] = y
        return out

    def group_meta(self, name):
        for g in self.r.get("groups", []):
            if g.get("name") == name:
                return g
        return {"name": name}

    def section_reparam(self, name, meta):
        pairs = self.reparam_pairs(name)
        if not pairs:
            return
        rows = []
        for ds, o, h in pairs:
            rows.append([ds, o["lobes"], o["modes"], o["rms"], h["rms"], ratio(h["rms"], o["rms"]), o.get("holdout_rms"), h.get("holdout_rms"),
                         ratio(h.get("holdout_rms"), o.get("holdout_rms")), o["seconds"], h["seconds"]])
        self.add(table(["dataset", "J", "K", "optimal RMS", "halfway RMS", "halfway ÷ optimal", "held-out optimal", "held-out halfway",
                        "÷", "time optimal s", "time halfway s"], rows))
        # per level, like the thesis's figure 4.3
        if HAVE_MPL:
            dss = sorted({ds for ds, _, _ in pairs})
            n = len(dss)
            cols = min(n, 4)
            fig, axes = plt.subplots((n + cols - 1) // cols, cols, figsize=(3.2 * cols, 2.6 * ((n + cols - 1) // cols)), squeeze=False)
            for i, ds in enumerate(dss):
                ax = axes[i // cols][i % cols]
                for _, o, h in pairs:
                    if o["dataset"] != ds or o["lobes"] != max(p[1]["lobes"] for p in pairs if p[0] == ds):
                        continue
                    for x, style, label in ((o, "-o", "optimal"), (h, "--s", "halfway")):
                        lv = sorted(x["levels"], key=lambda l: l["level"])
                        ax.plot([l["level"] for l in lv], [l["rms"] for l in lv], style, ms=3, label=f"{label} J={x['lobes']}")
                ax.set_title(ds, fontsize=8)
                ax.set_xlabel("mip level (0 = finest)", fontsize=7)
                ax.set_ylabel("RMS", fontsize=7)
                ax.tick_params(labelsize=6)
                ax.xaxis.set_major_locator(matplotlib.ticker.MaxNLocator(integer=True))
                ax.invert_xaxis()
                ax.legend(fontsize=6)
            for j in range(n, len(axes) * cols):
                axes[j // cols][j % cols].axis("off")
            self.image(fig, f"{name}-levels.png", f"{name}: RMS per mip level, optimal against halfway")

    def section_baselines(self, name):
        rows = []
        for x in self.srbf(name):
            b = self.baselines_of(x)
            if "svd" not in b:
                continue
            svd, pca, it = b.get("svd"), b.get("pca-view"), b.get("interp")
            hs = [("SRBF", x.get("holdout_rms")), ("SVD", svd.get("holdout_rms")), ("PCA", pca.get("holdout_rms") if pca else None)]
            best = min((v, k) for k, v in hs if v is not None)[1]
            rows.append([x["dataset"], f"{x['lobes']}/{x['modes']} {x['reparam']}", x["bytes_per_texel"], x.get("model_rms", x["rms"]),
                         x.get("holdout_rms"), f"{svd['rank']}: {fmt(svd['rms'])} / {fmt(svd['holdout_rms'])}",
                         f"{pca['rank']}: {fmt(pca['rms'])} / {fmt(pca['holdout_rms'])}" if pca else None,
                         it.get("holdout_rms") if it else None, best])
        if not rows:
            return
        self.add(f"Baselines at the SRBF model's size (finest level; bytes per texel of the model's fp32 planes, which the "
                 f"baselines may not exceed; rank: training RMS / held-out RMS). Held-out pairs: SRBF evaluates them; the "
                 f"baselines (and 'interp', the measured training values themselves, no compression) take the inverse-square-"
                 f"distance mean of their reconstruction at the {self.r.get('neighbours', 4)} nearest training pairs in (light, view).")
        self.add()
        self.add(table(["dataset", "J/K reparam", "bytes/texel", "SRBF train", "SRBF held-out", "SVD rank: train / held-out",
                        "per-view PCA rank: train / held-out", "interp held-out", "best held-out"], rows))

    def section_lobes_modes(self, name, meta):
        pairs = self.reparam_pairs(name) + [p for p in self.reparam_pairs("real") if p[1]["lobes"] == 20 and p[1]["modes"] == 3]
        if not pairs:
            return
        pairs.sort(key=lambda p: (p[0], p[1]["modes"], p[1]["lobes"]))
        rows = [[ds, o["lobes"], o["modes"], o["rms"], h["rms"], ratio(h["rms"], o["rms"]), o.get("holdout_rms"), h.get("holdout_rms"),
                 o["seconds"], h["seconds"], o["bytes_per_texel"]] for ds, o, h in pairs]
        self.add(table(["dataset", "J", "K", "optimal RMS", "halfway RMS", "halfway ÷ optimal", "held-out optimal", "held-out halfway",
                        "time optimal s", "time halfway s", "bytes/texel"], rows))
        dss = sorted(ds for ds in {p[0] for p in pairs} if len({p[1]["lobes"] for p in pairs if p[0] == ds}) >= 2)
        if HAVE_MPL and dss:
            fig, axes = plt.subplots(1, len(dss), figsize=(3.4 * len(dss), 2.8), squeeze=False)
            for i, ds in enumerate(dss):
                ax = axes[0][i]
                for k in (1, 2, 3):
                    for which, style in (("optimal", "-o"), ("halfway", "--s")):
                        pts = sorted(((p[1] if which == "optimal" else p[2]) for p in pairs if p[0] == ds and p[1]["modes"] == k),
                                     key=lambda x: x["lobes"])
                        if pts:
                            ax.plot([x["lobes"] for x in pts], [x["rms"] for x in pts], style, ms=3, label=f"K={k} {which}")
                ax.set_title(ds, fontsize=8)
                ax.set_xlabel("J", fontsize=7)
                ax.set_ylabel("RMS level 0", fontsize=7)
                ax.tick_params(labelsize=6)
                ax.legend(fontsize=5)
            self.image(fig, f"{name}-jk.png", f"{name}: RMS against J per K, optimal and halfway")

    def section_pareto(self, name, meta):
        xs = self.srbf(name)
        if not xs:
            return
        by_ds = OrderedDict()
        for x in xs:
            by_ds.setdefault(x["dataset"], []).append(x)
        summary = []
        self.add("The front is taken over the variants whose RMS is measured on the same pairs: a variant that fits only the "
                 "scene's directions (max_light_angle / max_view_angle below 90) is scored on those alone, so it is shown "
                 "but not ranked. Cost: the fit's CPU seconds (all threads of the process: the host's L-BFGS and lavapipe's "
                 "workers), which other work on the shared cores disturbs far less than wall time; where a row has no CPU "
                 f"time, its wall time. Ties: costs within {COST_TIE:.0%} and RMS within {ERROR_TIE:.1%} count as equal, so a "
                 "variant is off the front only when another is no worse in both and better beyond that in one." + (" 'no pruning' is the default's fit itself (pruning follows it), so the two rows' "
                 "difference in time is the measurement's noise." if any(x["variant"] == "no pruning" for x in xs) else ""))
        self.add()
        for ds, lst in by_ds.items():
            key, cost, ranked, front = pareto(lst)
            rows = [[x["variant"], x["rms"], x.get("holdout_rms"), x.get("cpu_seconds"), x["seconds"], x["seconds_finest"],
                     x["bytes_per_texel"], "yes" if x["_front"] else ("not ranked" if not comparable(x) else "")]
                    for x in sorted(lst, key=lambda x: x[cost])]
            self.add(f"**{ds}** (front by {'held-out' if key == 'holdout_rms' else 'training'} RMS against "
                     f"{'CPU' if cost == 'cpu_seconds' else 'wall'} time):")
            self.add()
            self.add(table(["variant", "RMS", "held-out RMS", "CPU s", "wall s", "level-0 wall s", "bytes/texel", "on the front"], rows))
            d = [x for x in lst if x["variant"] == "default"]
            if d:
                f2 = pareto(lst, like_for_like=True, mark=False)[3]
                summary.append(f"{ds}: the default is {'on' if d[0]['_front'] else '**not** on'} the front of all variants scored on "
                               f"every pair, and {'on' if d[0] in f2 else '**not** on'} the front of those that also keep the "
                               "mipmap term")
            if HAVE_MPL:
                fig, ax = plt.subplots(figsize=(6.4, 4.0))
                for x in ranked:
                    ax.plot(x[cost], x[key], "o", color="C3" if x["variant"] == "default" else ("C2" if x["_front"] else "C0"), ms=5)
                    ax.annotate(x["variant"], (x[cost], x[key]), fontsize=6, xytext=(3, 2), textcoords="offset points")
                f = sorted(front, key=lambda x: x[cost])
                ax.plot([x[cost] for x in f], [x[key] for x in f], "-", color="C2", lw=1, label="Pareto front")
                ax.set_xlabel(("CPU" if cost == "cpu_seconds" else "wall") + " seconds of the fit, whole pyramid")
                ax.set_ylabel(("held-out " if key == "holdout_rms" else "") + "RMS, level 0")
                ax.set_title(f"{ds}: run time against error (red: default)", fontsize=9)
                ax.legend(fontsize=7)
                self.image(fig, f"{name}-{ds}-pareto.png", f"{ds}: run time against error")
        for s in summary:
            self.add(f"- {s}.")
        self.add()

    def section_scaling(self, name, meta):
        xs = self.srbf(name)
        if not xs:
            return
        axis = meta.get("x", "texels")
        val = {"texels": lambda x: x["width"] * x["height"], "pairs": lambda x: x["training_pairs"], "lobes": lambda x: x["lobes"]}[axis]
        xs = sorted(xs, key=val)
        rows = [[x["dataset"], val(x), x["lobes"], x["rms"], x.get("holdout_rms"), x.get("cpu_seconds"), x["seconds"], x["seconds_finest"],
                 x.get("peak_rss_mib"), x.get("rss_growth_mib"), self.datasets.get(x["dataset"], {}).get("data_bytes_fp32", 0) / 2 ** 20,
                 x["store_bytes"] / 2 ** 20] for x in xs]
        self.add(table(["dataset", axis, "J", "RMS", "held-out RMS", "CPU s", "wall s", "level-0 wall s", "peak RSS MiB",
                        "RSS growth in the fit MiB", "data MiB (fp32)", "store MiB"], rows))
        cost = "cpu_seconds" if all(x.get("cpu_seconds") for x in xs) else "seconds"
        if len(xs) >= 2:
            a, b = xs[0], xs[-1]
            if val(b) != val(a) and a[cost] > 0:
                slope = math.log(b[cost] / a[cost]) / math.log(val(b) / val(a))
                self.add(f"{'CPU' if cost == 'cpu_seconds' else 'Wall'} time grows as {axis}^{slope:.2f} between the smallest and the largest.")
                self.add()
        if HAVE_MPL:
            fig, (ax, ax2) = plt.subplots(1, 2, figsize=(7.5, 3.0))
            if cost == "cpu_seconds":
                ax.loglog([val(x) for x in xs], [x["cpu_seconds"] for x in xs], "-^", label="CPU s, whole pyramid")
            ax.loglog([val(x) for x in xs], [x["seconds"] for x in xs], "-o", label="wall s, whole pyramid")
            ax.loglog([val(x) for x in xs], [x["seconds_finest"] for x in xs], "--s", label="wall s, level 0")
            ax.set_xlabel(axis)
            ax.set_ylabel("fit time s")
            ax.legend(fontsize=7)
            ax2.plot([self.datasets.get(x["dataset"], {}).get("data_bytes_fp32", 0) / 2 ** 20 for x in xs], [x.get("peak_rss_mib") or 0 for x in xs], "-o")
            ax2.set_xlabel("dataset MiB (fp32 values)")
            ax2.set_ylabel("peak RSS of the fit MiB")
            fig.suptitle(meta.get("title", name), fontsize=8)
            self.image(fig, f"{name}.png", meta.get("title", name))

    def section_stress(self, name, meta):
        xs = self.srbf(name)
        errs = [x for x in self.errors if x["group"] == name]
        rows = []
        for x in xs:
            d = self.datasets.get(x["dataset"], {})
            rel = ratio(x["rms"], x.get("data_rms")) if x.get("data_rms") else None
            ok = not x.get("nonfinite") and finite(x.get("rms")) and finite(x.get("holdout_rms"))
            rows.append([x["dataset"], d.get("description", ""), x["rms"], x.get("data_rms"), rel, x.get("holdout_rms"),
                         x.get("holdout_data_rms"), x.get("nonfinite"), x.get("pruned_lobes"), x["seconds"], "ok" if ok else "NON-FINITE"])
        for x in errs:
            rows.append([x["dataset"], "", None, None, None, None, None, None, None, None, "error: " + x["error"]])
        self.add(table(["dataset", "what", "RMS", "data RMS", "RMS ÷ data RMS", "held-out RMS", "held-out data RMS", "non-finite planes",
                        "lobes pruned", "time s", "result"], rows))

    def section_rendered(self):
        """What the viewer shows (compute/report/rendered_error.h): every SRBF row that measured it."""
        xs = [x for x in self.rows if x.get("method") == "srbf" and finite(x.get("render_centre_rms"))]
        if not xs:
            return
        self.add("## What the viewer shows: the rendered error")
        self.add()
        self.add("The finest level as a renderer shows it (compute/report/rendered_error.h; 256 direction pairs, at most 1024 2x2 "
                 "blocks): between texels (bilinear, four points per block) and between levels (LOD + 1/2), for each of the "
                 "viewer's filters, `parameters` (the sampler blends the planes) and `texels` (the model at each texel, colours "
                 "blended: the viewer's default unless the fit recommends parameters); the worst block over the median; the "
                 "seam (blocks across the edge against those inside, each relative to its own texels' error; 1 is none); "
                 "and the filter the fit records for viewers (parameters where it shows within 5% of texels'). "
                 "One progressive frame: the texels filter as a window shows it while the view moves (one texel per pixel "
                 "and frame, chosen with the filter's weights: the expected error of one frame, between texels / between "
                 "levels); a still view averages its frames and converges to the texels column. "
                 "Ratios in brackets: to the texel-centre RMS.")
        self.add()
        rows = []
        for x in xs:
            c = x["render_centre_rms"]

            def with_ratio(v):
                return f"{fmt(v)} ({fmt(ratio(v, c), 2)})" if finite(v) else "–"

            def pair(key):
                return f"{fmt(x.get(key + 'parameters'), 2)} / {fmt(x.get(key + 'texels'), 2)}"

            rows.append([x["group"], x["dataset"], x.get("variant") or "", f"{x.get('reparam')} {x.get('lobes')}/{x.get('modes')}", c,
                         f"{with_ratio(x.get('render_parameters_rms'))} / {with_ratio(x.get('render_texels_rms'))}",
                         f"{fmt(x.get('render_levels_parameters_rms'))} / {fmt(x.get('render_levels_texels_rms'))}",
                         f"{with_ratio(x.get('render_one_frame_rms'))} / {fmt(x.get('render_levels_one_frame_rms'))}",
                         pair("render_worst_block_"), pair("render_seam_"), x.get("render_recommended_filter")])
        self.add(table(["group", "dataset", "variant", "reparam J/K", "centres", "between texels: parameters / texels", "between levels: parameters / texels",
                        "one progressive frame: texels / levels", "worst block ÷ median", "seam", "recommended"], rows))
        if not all(finite(x.get("render_one_frame_rms")) for x in xs):
            self.add("(– under one progressive frame: a row measured before btf-bench recorded it; it fills when the row "
                     "runs again.)")
            self.add()
        texels = [ratio(x.get("render_texels_rms"), x["render_centre_rms"]) for x in xs]
        texels = [t for t in texels if finite(t)]
        if texels:
            self.add(f"Texel filtering between texels: {fmt(min(texels), 2)} to {fmt(max(texels), 2)} times the texel-centre RMS "
                     f"over these {len(texels)} fits.")
            self.add()

    def section_thesis(self):
        self.add("## The thesis's tables beside ours")
        self.add()
        self.add("Reconstruction RMS, J = 20, K = 3 (thesis: figures 4.4–4.6 captions, the RMS of two rendered images, one direction "
                 "pair each, on the original JPEG data at level 1 of 256x256; ours: over all pairs of the decoded PCA-compressed data, "
                 "level 0 of the 32x32 window or of the whole texture box-filtered to 32x32):")
        self.add()
        rows = []
        for m in MATERIALS + ("ceiling",):
            t = THESIS["figure_rms"].get(m)
            ours = {}
            for g in ("real", "real-reduced"):
                for ds, o, h in self.reparam_pairs(g):
                    if ds.startswith(m) and o["lobes"] == 20 and o["modes"] == 3:
                        ours[g] = (o, h)
            def pair(g):
                if g not in ours:
                    return None, None, None
                o, h = ours[g]
                return o["rms"], h["rms"], 1 - o["rms"] / h["rms"]
            to = ", ".join(fmt(v) for v in t["optimal"]) if t else "(no number in the text)"
            th = ", ".join(fmt(v) for v in t["halfway"]) if t else "(no number in the text)"
            tg = ", ".join(f"{(1 - a / b) * 100:.1f}%" for a, b in zip(t["optimal"], t["halfway"])) if t else None
            w = pair("real")
            s = pair("real-reduced")
            rows.append([m, f"fig. {t['figure']}" if t else "fig. 4.3 (plot only)", to, th, tg, w[0], w[1],
                         f"{w[2] * 100:.1f}%" if w[2] is not None else None, s[0], s[1], f"{s[2] * 100:.1f}%" if s[2] is not None else None])
        self.add(table(["material", "thesis source", "thesis optimal", "thesis halfway", "thesis gain", "ours window optimal",
                        "ours window halfway", "ours gain", "ours reduced optimal", "ours reduced halfway", "ours gain"], rows))
        self.add("Fit times (thesis table 4.1: 256x256, J = 20, K = 3, down to the level given; ours: this run's 32x32 windows "
                 "(wall time on the shared machine), and an extrapolation to the thesis's fit: the window's level-0 seconds per "
                 "texel times the texels of levels L..8 of 256x256 (21,845 down to level 1, 87,381 down to level 0). The full-size "
                 "fit measured on the idle machine (docs/MEASUREMENTS.md, corduroy, optimal) took 379 s down to level 1 and "
                 "1546 s down to level 0):")
        self.add()
        rows = []
        for m, rep, text, secs, lvl in THESIS["times"]:
            ours = [x for x in self.srbf("real", reparam=rep, lobes=20, modes=3) if x["dataset"].startswith(m)]
            o = ours[0] if ours else None
            texels = sum((256 >> l) ** 2 for l in range(lvl, 9))
            ext = o["seconds_finest"] / (o["width"] * o["height"]) * texels if o else None
            rows.append([m, rep, text, lvl, o["seconds"] if o else None, ext, ratio(secs, ext)])
        self.add(table(["material", "reparam", "thesis time", "thesis to level", "ours: 32x32 window s", "ours extrapolated s",
                        "thesis ÷ ours"], rows))
        bpt = {}
        for x in self.srbf():
            bpt[(x["lobes"], x["modes"])] = x["bytes_per_texel"] if x.get("pruned_lobes") == 0 else bpt.get((x["lobes"], x["modes"]), x["bytes_per_texel"])
        rows = []
        for J, K, lvl, mb in THESIS["model_sizes"]:
            texels = sum((256 >> l) ** 2 for l in range(lvl, 9))
            b = bpt.get((J, K))
            rows.append([J, K, lvl, f"{mb} MB", b, b * texels / 1e6 if b else None])
        self.add("Model sizes for 256x256 (thesis table 4.3, parameters as doubles; ours: the model file's fp32 planes per texel, "
                 "from this run, times the texels of levels L..8; the Bonn data itself is 314–346 MB as JPEG, table 4.2, and "
                 "6561 x 256 x 256 x 3 bytes = 1.29 GB as 8-bit values):")
        self.add()
        self.add(table(["J", "K", "down to level", "thesis", "ours bytes/texel", "ours MB"], rows))

    def notes(self):
        """The matrix's notes: the run's copy, else the matrix file's (notes written after the run)."""
        if self.r.get("notes"):
            return self.r["notes"]
        try:
            with open(self.r.get("matrix_file", "")) as f:
                return json.load(f).get("notes", [])
        except (OSError, ValueError):
            return []

    def section_notes(self):
        self.add("## What differs from the thesis, and what was not run")
        self.add()
        for n in self.notes():
            self.add(f"- {n}")
        nr = self.r.get("not_run", [])
        if nr:
            by = defaultdict(list)
            for x in nr:
                by[(x["group"], x["reason"])].append(x["dataset"])
            for (g, reason), dss in by.items():
                self.add(f"- Not run, group `{g}` ({len(dss)} rows: {', '.join(sorted(set(dss)))}): {reason}.")
        for x in self.errors:
            self.add(f"- Error in group `{x['group']}`, {x['dataset']} ({x.get('variant')}): {x['error']}")
        self.add()

    def build(self):
        self.header()
        self.headline()
        for g in self.r.get("groups", []):
            name = g["name"]
            if name not in self.groups:
                continue
            self.add(f"## {g.get('title', name)}")
            self.add()
            if g.get("notes"):
                self.add(g["notes"])
                self.add()
            kind = g.get("report", "")
            if kind == "reparam":
                self.section_reparam(name, g)
            elif kind == "lobes-modes":
                self.section_lobes_modes(name, g)
            elif kind == "pareto":
                self.section_pareto(name, g)
            elif kind == "scaling":
                self.section_scaling(name, g)
            elif kind == "stress":
                self.section_stress(name, g)
            else:
                rows = [[x["dataset"], x["variant"], x.get("lobes"), x.get("modes"), x.get("reparam"), x["rms"], x.get("holdout_rms"),
                         x["seconds"]] for x in self.srbf(name)]
                self.add(table(["dataset", "variant", "J", "K", "reparam", "RMS", "held-out RMS", "time s"], rows))
            if g.get("baselines"):
                self.section_baselines(name)
        self.section_rendered()
        if any(x["group"] in ("real", "real-reduced") for x in self.rows):
            self.section_thesis()
        self.section_notes()
        if not HAVE_MPL:
            self.add("(No plots: matplotlib is not installed; `scripts/install-deps.sh` installs python3-matplotlib.)")
            self.add()
        return "\n".join(self.lines)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("results", help="results.json written by btf-bench")
    ap.add_argument("--markdown", required=True, help="the report to write")
    ap.add_argument("--plots", required=True, help="folder for the PNG plots")
    args = ap.parse_args()
    with open(args.results) as f:
        results = json.load(f)
    report = Report(results, args.markdown, args.plots)
    text = report.build()
    os.makedirs(os.path.dirname(os.path.abspath(args.markdown)), exist_ok=True)
    tmp = args.markdown + ".tmp"
    with open(tmp, "w") as f:
        f.write(text)
    os.replace(tmp, args.markdown)
    print(f"plot_results: wrote {args.markdown} and {len(report.images)} plots in {args.plots}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
