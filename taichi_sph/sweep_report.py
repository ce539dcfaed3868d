"""A sweep's fragility fits and its one-page report (matplotlib PNG + an HTML page with the
tables). Reads only the results table; never imports Taichi."""
from __future__ import annotations

import html
from pathlib import Path

import numpy as np

from .fragility import fit_lognormal, grouped_counts, probability

#: the intensity measures the fragility curves are drawn against: column, label
IMS = (("pga_g", "PGA [g]"), ("arias_m_s", "Arias intensity [m/s]"))
#: displacements below this are drawn at it on log axes (a block that did not slide is 0)
FLOOR_M = 1e-4


def _ok(df):
    if df.empty or "displacement_m" not in df.columns:
        return df.iloc[0:0]
    d = df[(df["status"] == "ok") & np.isfinite(df["displacement_m"].astype(float))]
    return d


def fragilities(df, thresholds) -> dict:
    """For each threshold (m) and IM: the lognormal MLE fit of P(displacement > threshold)
    with the counts at each IM value."""
    d = _ok(df)
    out = dict(n_runs=int(len(df)), n_ok=int(len(d)), curves=[])
    for th in thresholds:
        for col, _ in IMS:
            if col not in d.columns or d.empty:
                continue
            im = d[col].to_numpy(float)
            y = d["displacement_m"].to_numpy(float) > th
            fit = fit_lognormal(im, y)
            out["curves"].append(dict(threshold_m=float(th), im=col, **fit,
                                      counts=grouped_counts(im, y)))
    return out


def _loglog_floor(v):
    v = np.asarray(v, float)
    return np.where(v > FLOOR_M, v, FLOOR_M)


def _legend(ax, **kw):
    if ax.get_legend_handles_labels()[0]:
        ax.legend(**kw)


def report(df, frag: dict, out: Path, title="sweep") -> list[Path]:
    """``out/report.png`` (fragility vs PGA and Arias, IDA per record, SPH vs Newmark) and
    ``out/report.html`` (the figure, the fits and the results table)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    out = Path(out)
    d = _ok(df)
    fig, axes = plt.subplots(2, 2, figsize=(12, 9), dpi=100)
    for ax, (col, label) in zip(axes[0], IMS):
        curves = [c for c in frag.get("curves", []) if c["im"] == col]
        if not d.empty and col in d.columns:
            grid = np.geomspace(max(d[col].min() * 0.5, 1e-6), d[col].max() * 2.0, 200)
        for k, c in enumerate(curves):
            pts = c["counts"]
            x = [p["im"] for p in pts]
            frac = [p["exceeded"] / p["n"] for p in pts]
            size = [12 + 6 * p["n"] for p in pts]
            ax.scatter(x, frac, s=size, color=f"C{k}", alpha=0.6, edgecolor="k", lw=0.4)
            if c["status"] == "ok":
                ax.plot(grid, probability(grid, c["theta"], c["beta"]), color=f"C{k}",
                        label=f"D > {c['threshold_m']:g} m: median {c['theta']:.3g}, "
                              f"beta {c['beta']:.2f} ({c['n_exceeded']}/{c['n']})")
            else:
                ax.plot([], [], color=f"C{k}", label=f"D > {c['threshold_m']:g} m: no fit, "
                                                     f"{c['status']} ({c['n_exceeded']}/{c['n']})")
        ax.set_xscale("log")
        ax.margins(x=0.08)
        ax.set_ylim(-0.03, 1.03)
        ax.set_xlabel(label)
        ax.set_ylabel("P(displacement > threshold)")
        ax.set_title(f"Fragility against {label.split(' [')[0]} (lognormal, maximum "
                     f"likelihood)\ndots: fraction of the runs at that value exceeding "
                     f"(size ~ runs)", fontsize=8)
        ax.grid(alpha=0.3, which="both")
        _legend(ax, fontsize=7, loc="upper left")
    ax = axes[1, 0]
    if not d.empty:
        for k, (rec, g) in enumerate(d.groupby("record", sort=True)):
            for sid, gs in g.groupby(g["sample_id"].fillna(-1), sort=True):
                gs = gs.sort_values("pga_g")
                ax.plot(gs["pga_g"], _loglog_floor(gs["displacement_m"]), "o-", ms=3, lw=1,
                        color=f"C{k % 10}", alpha=0.8 if sid == -1 else 0.35,
                        label=rec if sid in (-1, 0) else None)
    ax.set_yscale("log")
    ax.set_xlabel("PGA [g]")
    ax.set_ylabel("displacement [m]")
    ax.set_title(f"IDA: displacement against PGA per record (below {FLOOR_M:g} m drawn at it)",
                 fontsize=8)
    ax.grid(alpha=0.3, which="both")
    _legend(ax, fontsize=6, ncol=2)
    ax = axes[1, 1]
    if not d.empty:
        est = [("newmark_rigid_m", "rigid-block Newmark", "o")] + \
            [(c, f"Jibson (2007) {c.split('_')[1]}", "^") for c in sorted(d.columns)
             if c.startswith("jibson_") and c.endswith("_m")]
        for k, (col, lab, mk) in enumerate(est):
            if col not in d.columns:
                continue
            ok = d[col].notna()
            ax.scatter(_loglog_floor(d.loc[ok, col]), _loglog_floor(d.loc[ok, "displacement_m"]),
                       s=14, marker=mk, color=f"C{k}", alpha=0.7, label=lab)
        lim = [FLOOR_M * 0.7, max(1.0, float(np.nanmax(_loglog_floor(d["displacement_m"])))) * 1.5]
        xs = np.array(lim)
        ax.plot(xs, xs, "k-", lw=0.8, label="1:1")
        ax.plot(xs, 3 * xs, "k:", lw=0.8, label="factor 3")
        ax.plot(xs, xs / 3, "k:", lw=0.8)
        ax.set_xlim(lim)
        ax.set_ylim(lim)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("Newmark estimate [m] (same record, k_y of the section)")
    ax.set_ylabel("SPH displacement [m]")
    ax.set_title(f"SPH against Newmark (zeros drawn at {FLOOR_M:g} m)", fontsize=8)
    ax.grid(alpha=0.3, which="both")
    _legend(ax, fontsize=7)
    n_fail = int((df["status"] != "ok").sum())
    fig.suptitle(f"{title}: {len(df)} runs, {len(d)} ok, {n_fail} failed", fontsize=11)
    fig.tight_layout()
    png = out / "report.png"
    fig.savefig(png)
    plt.close(fig)

    rows = []
    for c in frag.get("curves", []):
        fit = (f"{c['theta']:.4g}", f"{c['beta']:.3f}",
               f"{c['se_ln_theta']:.3f}", f"{c['se_beta']:.3f}") if c["status"] == "ok" \
            else ("", "", "", "")
        rows.append("<tr>" + "".join(f"<td>{html.escape(str(v))}</td>" for v in
                                     (c["threshold_m"], c["im"], c["n"], c["n_exceeded"],
                                      c["status"], *fit)) + "</tr>")
    cols = [c for c in ("record", "level", "level_value", "sample_id", "status", "pga_g",
                        "arias_m_s", "displacement_m", "ky_g", "newmark_rigid_m", "wall_s",
                        "error") if c in df.columns]
    page = f"""<!doctype html><html><head><meta charset="utf-8"><title>{html.escape(title)}</title>
<style>body{{font-family:sans-serif;max-width:1200px;margin:auto}} table{{border-collapse:collapse;font-size:12px}}
td,th{{border:1px solid #ccc;padding:2px 6px}}</style></head><body>
<h1>{html.escape(title)}</h1>
<p>{len(df)} runs, {len(d)} ok, {n_fail} failed. Fragility: P(D &gt; d | IM) = &Phi;(ln(IM/&theta;)/&beta;),
maximum likelihood over the runs, standard errors from the observed information.</p>
<img src="report.png" style="width:100%">
<h2>Fragility fits</h2>
<table><tr><th>threshold [m]</th><th>IM</th><th>runs</th><th>exceeding</th><th>status</th>
<th>median &theta;</th><th>&beta;</th><th>se ln &theta;</th><th>se &beta;</th></tr>
{''.join(rows)}</table>
<h2>Runs</h2>
{df[cols].to_html(index=False, float_format=lambda v: f"{v:.4g}", na_rep="")}
</body></html>
"""
    page_path = out / "report.html"
    page_path.write_text(page)
    return [png, page_path]
