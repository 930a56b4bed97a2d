"""The experiment's report: ``report.md``, a self-contained ``report.html``, the figures
(PNG) and ``results.json``, with every table of the paper beside the values computed here.

:func:`write_report` is the entry point. The report shows, in the paper's order: the plan
and seeds (base seed, per-phase derivation, common random numbers on/off), the software
versions and the time of each phase; Table I (factor levels); the effects with Lenth's
active set and the normal/half-normal plots (Fig. 4); Levene's test of the raw response;
the power transformation (both criteria and the paper's lambda = -1.3); Table II (Levene
after the transformation); Table III (ANOVA of the transformed response); the residual
checks with their diagnostic plots; Table IV (3^k levels); the fit of the paper's
eq. (21) against eq. (22), Table V (regression ANOVA), Table VI (coefficients); the model
actually used (model search), its canonical analysis and the fitted surface as a
contour over the first two response-surface factors the chosen model contains (others
at the optimum); Table VII (optimum), including the paper's own eq. (22) minimised over
the box; Table VIII (t-test), with, under common random numbers, how much the pairing of
load realisations lowers the noise of the comparison; the slack-bus voltage figures
(Figs. 5 and 6) and the objective's distribution; and the notes.

Every comparison ends with a one-line *reading* computed from the numbers ("same active
set", "lambda differs: ..."). Sections whose results are missing (no significant factor,
so no response surface; no traces) are left out and the notes say why.

Units: factors (gains K_A, droops R) in pu, the objective f of eq. (20) in pu*s, time in
s, voltages in pu; the transformed response in (pu*s)^lambda. Figures are built with
:class:`matplotlib.figure.Figure` (no pyplot), so nothing depends on a display.
"""

from __future__ import annotations

import base64
import html
import math
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from doe_tuner.report import format_number
from grid_tuning.experiment import paper_values as paper
from grid_tuning.experiment.pipeline import PHASES, ExperimentResults
from grid_tuning.experiment.results_json import SEED_RULE, planned_phases, write_results_json

__all__ = ["FIGURES", "Table", "fmt", "summary_lines", "write_report"]

#: File name -> what it shows (only those whose data exist are written).
FIGURES = {
    "fig4_normal_effects.png": "Normal probability plot of the effects (Fig. 4)",
    "fig4_halfnormal_effects.png": "Half-normal probability plot of the effects",
    "screening_residuals.png": "Residual diagnostics of the screening ANOVA",
    "rsm_contour.png": "Fitted response surface (contour) with the optimum and design points",
    "fig5_validation_traces.png": "Slack-bus voltage observations of the validation runs "
                                  "(Fig. 5)",
    "fig6_validation_mean.png": "Average slack-bus voltage of the validation runs (Fig. 6)",
    "validation_objective.png": "Distribution of the objective at both parameter sets",
}

PU_S = "pu·s"


# ------------------------------------------------------------------ formatting

def fmt(v, digits: int = 5) -> str:
    """A number for a report table (:func:`doe_tuner.report.format_number`, 5 digits)."""
    return format_number(v, digits)


def _p(v) -> str:
    return fmt(v, 3)


def _pv(v) -> str:
    """A published value as printed (``0.0000`` p-values of Table III as ``< 5e-05``)."""
    if v is None:
        return ""
    if isinstance(v, str):
        return v
    if isinstance(v, int):
        return str(v)
    return "< 5e-05" if v == 0 else f"{v:g}"


def _names(terms: Sequence[str]) -> str:
    return ", ".join(f"{t} ({paper.letter_of(t)})" for t in terms) if terms else "none"


@dataclass
class Table:
    """A rendered table: ``header``, string ``rows``, the indices of the columns that
    hold the paper's values (``paper_cols``), a ``caption`` and a one-line ``reading``."""

    caption: str
    header: list[str]
    rows: list[list[str]]
    reading: str = ""
    paper_cols: set[int] = field(default_factory=set)
    note: str = ""


@dataclass
class _Doc:
    seed: int | None = None
    blocks: list = field(default_factory=list)

    def h(self, level: int, text: str):
        self.blocks.append(("h", level, text))

    def p(self, text: str):
        self.blocks.append(("p", text))

    def ul(self, items: Sequence[str]):
        self.blocks.append(("ul", list(items)))

    def table(self, table: Table):
        if self.seed is not None:  # every table names the experiment it comes from
            table.caption += f" (seed {self.seed})"
        self.blocks.append(("table", table))

    def fig(self, name: str, caption: str):
        self.blocks.append(("fig", name, caption))


# ------------------------------------------------------------------ figures

def _save(fig: Figure, path: Path) -> Path:
    fig.savefig(path, dpi=100)
    return path


def _effects_figure(r: ExperimentResults, half: bool) -> Figure:
    from scipy import stats

    from doe_tuner.plotting import half_normal_plot, normal_plot

    plot = half_normal_plot if half else normal_plot
    title = ("Half-normal plot of effects" if half else "Fig. 4 — normal plot of effects")
    fig = plot(r.screening, seed=r.config.seed, title=title)
    ax = fig.axes[0]
    # keep the quantile axis on the points (the reference line would stretch it)
    m = len(r.screening.table)
    top = float(stats.norm.ppf(0.5 + 0.5 * (m - 0.5) / m if half else 1 - 0.5 / m))
    ax.set_ylim(-0.1 if half else -top - 0.4, top + 0.4)
    ax.set_ylabel("half-normal quantile [-]" if half else "normal quantile [-]")
    ax.set_xlabel(("|effect| " if half else "effect ") + f"on f [{PU_S}] (raw response, "
                  f"{r.screening.criterion.upper()} criterion)")
    fig.tight_layout()
    return fig


def _lambda_unit(lmbda: float) -> str:
    return f"(pu·s)^{fmt(lmbda, 3)}" if lmbda not in (0.0, 1.0) else (
        "ln(pu·s)" if lmbda == 0.0 else PU_S)


def _residuals_figure(r: ExperimentResults) -> Figure:
    from scipy import stats

    res = r.anova.residuals.to_numpy(dtype=float)
    fitted = r.anova.fitted.to_numpy(dtype=float)
    unit = _lambda_unit(r.lmbda)
    fig = Figure(figsize=(13.0, 4.2))
    axes = fig.subplots(1, 3)
    (osm, osr), (slope, intercept, _) = stats.probplot(res, dist="norm")
    axes[0].scatter(osm, osr, s=14)
    axes[0].plot(osm, slope * np.asarray(osm) + intercept, color="0.4", lw=0.8, ls="--")
    axes[0].set_xlabel("theoretical normal quantile [-]")
    axes[0].set_ylabel(f"ordered residual [{unit}]")
    axes[0].set_title(f"Normal Q-Q (Shapiro-Wilk p = {_p(r.assumptions.shapiro.p)})"
                      if r.assumptions is not None else "Normal Q-Q")
    axes[1].scatter(fitted, res, s=14)
    axes[1].axhline(0, color="0.4", lw=0.8)
    axes[1].set_xlabel(f"fitted transformed response [{unit}]")
    axes[1].set_ylabel(f"residual [{unit}]")
    axes[1].set_title("Residuals vs fitted")
    order = np.arange(1, len(res) + 1)
    axes[2].plot(order, res, marker="o", ms=3, lw=0.6)
    axes[2].axhline(0, color="0.4", lw=0.8)
    axes[2].set_xlabel("run (order of the plan = standard order) [-]")
    axes[2].set_ylabel(f"residual [{unit}]")
    dw = r.assumptions.durbin_watson if r.assumptions is not None else None
    axes[2].set_title("Residuals vs run order" + (f" (DW = {fmt(dw.statistic, 3)}, "
                                                  f"p = {_p(dw.p)})" if dw else ""))
    for ax in axes:
        ax.grid(True, lw=0.3)
        ax.title.set_fontsize(10)
    fig.suptitle(f"Screening ANOVA residuals, y* = sign(λ) y^λ, λ = {fmt(r.lmbda, 4)} "
                 f"(seed {r.config.seed})")
    fig.tight_layout()
    return fig


def _rsm_factors(r: ExperimentResults) -> list[str]:
    return [c for c in r.rsm_data.columns if c not in ("y", "seed")]


def _unit_of(name: str) -> str:
    return "pu (gain)" if name.upper().startswith("K") else "pu (droop)" if \
        name.upper().startswith("R") else "pu"


def _surface_axes(r: ExperimentResults) -> list[str]:
    """The contour's two factors: the first response-surface factors that the chosen model
    contains (a factor the model dropped would give flat bands), then the others."""
    factors = _rsm_factors(r)
    used = [f for f in factors if f in r.rsm_fits[r.rsm_model].variables]
    return (used + [f for f in factors if f not in used])[:2]


def _surface_figure(r: ExperimentResults) -> Figure:
    model = r.rsm_fits[r.rsm_model]
    factors = _surface_axes(r)
    fixed = {**r.config.normal_parameters, **{k: v for k, v in r.optimum.x.items()}}
    fig = Figure(figsize=(6.8, 5.4))
    ax = fig.add_subplot(1, 1, 1)
    cf = r.config.factors
    if len(factors) == 1:
        a = factors[0]
        xs = np.linspace(cf[a].low, cf[a].high, 300)
        frame = pd.DataFrame({k: np.full(len(xs), v) for k, v in fixed.items()})
        frame[a] = xs
        ax.plot(xs, model.predict(frame), label=f"model ({r.rsm_model})")
        ax.scatter(r.rsm_data[a], r.rsm_data["y"], s=16, color="0.3", label="design runs")
        ax.scatter([r.optimum.x[a]], [r.optimum.y], marker="*", s=200, color="tab:red",
                   label="optimum", zorder=5)
        ax.set_xlabel(f"{a} [{_unit_of(a)}]")
        ax.set_ylabel(f"objective f [{PU_S}]")
        ax.legend(fontsize=8)
    else:
        a, b = factors[:2]
        xs = np.linspace(cf[a].low, cf[a].high, 121)
        ys = np.linspace(cf[b].low, cf[b].high, 121)
        gx, gy = np.meshgrid(xs, ys)
        frame = pd.DataFrame({k: np.full(gx.size, v) for k, v in fixed.items()})
        frame[a], frame[b] = gx.ravel(), gy.ravel()
        z = np.asarray(model.predict(frame), dtype=float).reshape(gx.shape)
        cs = ax.contourf(gx, gy, z, levels=20, cmap="viridis")
        ax.contour(gx, gy, z, levels=10, colors="k", linewidths=0.4)
        fig.colorbar(cs, ax=ax, label=f"predicted objective f [{PU_S}]")
        pts = r.rsm_data[[a, b]].drop_duplicates()
        ax.scatter(pts[a], pts[b], s=22, color="white", edgecolor="k", label="design points",
                   clip_on=False, zorder=4)
        ax.scatter([r.optimum.x.get(a, fixed.get(a))], [r.optimum.x.get(b, fixed.get(b))],
                   marker="*", s=260, color="tab:red", edgecolor="k", label="optimum",
                   zorder=5, clip_on=False)
        ax.set_xlabel(f"{a} [{_unit_of(a)}]")
        ax.set_ylabel(f"{b} [{_unit_of(b)}]")
        ax.legend(fontsize=8, loc="upper right")
        others = [f"{k} = {fmt(v, 4)}" for k, v in fixed.items()
                  if k in model.variables and k not in (a, b)]
        if others:
            ax.text(0.01, 0.01, "others at the optimum: " + ", ".join(others),
                    transform=ax.transAxes, fontsize=7, color="white")
    ax.set_title(f"Response surface: {r.rsm_model} (seed {r.config.seed})", fontsize=10)
    fig.tight_layout()
    return fig


def _trace_arrays(outcomes) -> tuple[np.ndarray, np.ndarray] | None:
    series = [(np.asarray(o.traces.get("t", []), float), np.asarray(o.traces.get("vt", []),
                                                                       float))
              for o in outcomes]
    series = [(t, v) for t, v in series if len(t) and len(t) == len(v)]
    if not series:
        return None
    n = min(len(t) for t, _ in series)
    return series[0][0][:n], np.array([v[:n] for _, v in series])


def _traces_figure(r: ExperimentResults, mean: bool) -> Figure | None:
    sets = [("normal parameters", r.validation_normal, "tab:blue"),
            ("optimum", r.validation_optimum, "tab:red")]
    arrays = [(label, _trace_arrays(outs), color) for label, outs, color in sets]
    if all(a is None for _, a, _ in arrays):
        return None
    fig = Figure(figsize=(8.0, 4.6))
    ax = fig.add_subplot(1, 1, 1)
    for label, arr, color in arrays:
        if arr is None:
            continue
        t, v = arr
        if mean:
            ax.plot(t, v.mean(axis=0), color=color, lw=1.4,
                    label=f"{label}: mean of {len(v)}")
        else:
            for i, row in enumerate(v):
                ax.plot(t, row, color=color, lw=0.6, alpha=0.45,
                        label=f"{label} ({len(v)} runs)" if i == 0 else None)
    bus = r.config.trace_bus
    ax.ticklabel_format(axis="y", useOffset=False)
    ax.set_xlabel("time t [s]")
    ax.set_ylabel(f"terminal voltage V_t of bus {bus} [pu]")
    what = "Fig. 6 — average" if mean else "Fig. 5 — observations of the"
    ax.set_title(f"{what} slack-bus (bus {bus}) voltage, validation runs "
                 f"(seed {r.config.seed})", fontsize=10)
    ax.grid(True, lw=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def _objective_figure(r: ExperimentResults) -> Figure:
    normal = [o.objective for o in r.validation_normal]
    opt = [o.objective for o in r.validation_optimum]
    fig = Figure(figsize=(6.0, 4.6))
    ax = fig.add_subplot(1, 1, 1)
    ax.boxplot([normal, opt], widths=0.5)
    ax.set_xticks([1, 2], [f"normal (n = {len(normal)})", f"optimum (n = {len(opt)})"])
    rng = np.random.default_rng(0)  # fixed jitter: the same figure every time
    for i, (vals, color) in enumerate(((normal, "tab:blue"), (opt, "tab:red")), start=1):
        ax.scatter(i + rng.uniform(-0.12, 0.12, len(vals)), vals, s=16, color=color,
                   alpha=0.8, zorder=3)
    ax.set_ylabel(f"objective f [{PU_S}]")
    t = r.ttest
    ax.set_title(f"Objective at both parameter sets (seed {r.config.seed})"
                 + (f"\none-sided p = {_p(t.p)}" if t is not None else ""), fontsize=10)
    ax.grid(True, axis="y", lw=0.3)
    fig.tight_layout()
    return fig


# ------------------------------------------------------------------ sections

def _paper_factor_set(r: ExperimentResults) -> bool:
    return set(r.config.factors) == set(paper.TABLE_I)


def _section_plan(doc: _Doc, r: ExperimentResults, versions, mcap_path):
    c = r.config
    doc.h(2, "Plan, seeds, software and time")
    load = c.load
    doc.p(f"Case `{c.case}`; every run {fmt(c.t_final)} s with step {fmt(c.dt)} s; load "
          f"penetration λ_i = {fmt(100 * load['penetration'])} % ({load['noise']} noise), "
          f"slope m uniform in ±{fmt(100 * load['slope_max'])} %/s (paper: 30 s, 0.2 s, "
          f"0.5 %, ±0.2 %). Significance α = {fmt(c.alpha)}; execution mode `{c.mode}`"
          + (f" with {c.workers} worker(s)" if c.mode == "nodes" else "") + ".")
    crn = "on" if c.common_random_numbers else "off"
    doc.p(f"**Seeds.** Base seed {c.seed}; common random numbers {crn}. Rule: {SEED_RULE}.")
    rows = []
    for phase in planned_phases(r):
        i = PHASES.index(phase)
        seeds = [o.spec.seed for o in r.outcomes.get(phase, [])]
        distinct = len(set(seeds))
        rows.append([phase, str(i), str(len(seeds)), str(distinct),
                     ", ".join(str(s) for s in seeds[:3]) + (" …" if len(seeds) > 3 else "")])
    doc.table(Table("Runs and seeds per phase", ["phase", "phase index", "runs",
                                                 "distinct seeds", "first seeds"], rows))
    if versions:
        doc.table(Table("Software versions", ["software", "version"],
                        [[str(k), str(v)] for k, v in versions.items()]))
    else:
        doc.p("Software versions: not given.")
    if r.timings:
        rows = [[k, fmt(v, 4)] for k, v in r.timings.items()]
        if "total" not in r.timings:
            rows.append(["total (phases)", fmt(sum(r.timings.values()), 4)])
        doc.table(Table("Wall time of each phase", ["phase", "time [s]"], rows))
    doc.p("MCAP recording: " + (f"`{mcap_path}` (everything on the wire, the plan in its "
                                "metadata; `gridtune analyze mcap` reproduces results.json)"
                                if mcap_path else "none (not recorded)") + ".")


def _section_table1(doc: _Doc, r: ExperimentResults):
    rows, diffs = [], []
    for name, f in r.config.factors.items():
        p = paper.TABLE_I.get(name)
        rows.append([name, f.code, fmt(f.low), fmt(f.high), fmt(f.normal),
                     _pv(p["low"]) if p else "—", _pv(p["high"]) if p else "—",
                     _pv(p["normal"]) if p else "—", p["code"] if p else "—"])
        if p is None:
            diffs.append(f"{name} is not a factor of the paper")
        elif (f.low, f.high, f.normal, f.code) != (p["low"], p["high"], p["normal"],
                                                    p["code"]):
            diffs.append(f"{name} differs")
    missing = [n for n in paper.TABLE_I if n not in r.config.factors]
    if missing:
        diffs.append(f"reduced plan: {', '.join(missing)} not varied (left at the case's "
                     "own values)")
    reading = ("same factors, levels, normal values and codes as the paper" if not diffs
               else "; ".join(diffs) + "; the levels of the factors in common are "
               + ("the same" if all("differs" not in d for d in diffs) else "not all the same"))
    doc.table(Table("Table I — design factor levels [pu]",
                    ["factor", "code", "low", "high", "normal", "paper low", "paper high",
                     "paper normal", "paper code"], rows, reading, {5, 6, 7, 8}))


def _expected_active(r: ExperimentResults) -> list[str]:
    names = set(r.config.factors)
    return [t for t in paper.ACTIVE_EFFECTS if set(t.split(":")) <= names]


def _section_screening(doc: _Doc, r: ExperimentResults, figs: dict[str, Path]):
    s = r.screening
    k = len(r.config.factors)
    doc.h(2, f"Screening: 2^{k} factorial ({len(r.screening_data)} runs)")
    le = s.lenth
    table = s.table.sort_values("abs", ascending=False)
    expected = _expected_active(r)
    n_show = min(len(table), max(15, len(s.active) + 5))
    rows = [[t, paper.letter_of(t), fmt(row["effect"]), fmt(row["t_lenth"], 4),
             fmt(bool(row["active"])), "yes" if t in expected else ""]
            for t, row in table.head(n_show).iterrows()]
    ours, theirs = set(s.active), set(expected)
    if ours == theirs:
        reading = f"same active set as the paper: {_names(sorted(ours, key=s.active.index))}"
    else:
        extra = [t for t in s.active if t not in theirs]
        missed = [t for t in expected if t not in ours]
        reading = ("active set differs: " + (f"only here {_names(extra)}" if extra else "")
                   + ("; " if extra and missed else "")
                   + (f"not found here {_names(missed)}" if missed else "")
                   + (f" (expected false positives of the individual ME criterion over "
                      f"{le.m} effects ≈ {fmt(le.m * le.alpha, 2)})"
                      if extra and s.criterion == "me" else ""))
    doc.table(Table(f"Effects on f [{PU_S}], largest {n_show} of {len(table)} by |effect| "
                    "(all in results.json)",
                    ["effect", "code", f"estimate [{PU_S}]", "effect / PSE", "active here",
                     "active in paper"], rows, reading, {5}))
    doc.p(f"Lenth: PSE = {fmt(le.pse)} {PU_S}, ME = {fmt(le.me)}, SME = {fmt(le.sme)} "
          f"(t = {fmt(le.t_me, 4)} / {fmt(le.t_sme, 4)} on {fmt(le.dof, 4)} DoF, α = "
          f"{fmt(le.alpha)}); criterion `{s.criterion}`; active: {_names(s.active)}. The "
          "paper read its active effects D, E, F, DE off the normal plot (Fig. 4).")
    if "fig4_normal_effects.png" in figs:
        doc.fig("fig4_normal_effects.png", f"Fig. 4 — normal plot of the effects on f "
                f"[{PU_S}], active effects labelled (seed {r.config.seed})")
    if "fig4_halfnormal_effects.png" in figs:
        doc.fig("fig4_halfnormal_effects.png", f"Half-normal plot of |effects| [{PU_S}] "
                f"(seed {r.config.seed})")

    # Levene on the raw response
    if r.levene_raw is not None and len(r.levene_raw):
        rows = []
        for f, row in r.levene_raw.iterrows():
            pp = paper.LEVENE_RAW.get(f, {}).get("p")
            rows.append([f, paper.letter_of(f), fmt(row["statistic"]), _p(row["p"]),
                         fmt(row["p"] >= r.config.alpha), _p(pp) if pp is not None else "—"])
        failing = [f for f, row in r.levene_raw.iterrows() if row["p"] < r.config.alpha]
        kap = r.levene_raw.loc["KA1", "p"] if "KA1" in r.levene_raw.index else None
        reading = (f"raw response heteroscedastic here in {_names(failing)}" if failing
                   else "no factor fails Levene on the raw response here")
        if kap is not None:
            reading += (f"; KA1 (E): p = {_p(kap)} here vs {_p(paper.LEVENE_RAW['KA1']['p'])} "
                        "in the paper — " + ("both reject" if kap < r.config.alpha
                                             else "the paper rejects, we do not"))
        doc.table(Table(f"Levene's test of the raw response by active factor "
                        f"({r.levene_raw['center'].iloc[0]}-centred; paper: text of §IV)",
                        ["factor", "code", "statistic", "p", "passes", "paper p"], rows,
                        reading, {5}))

    # transformation
    tr = r.transformation
    if tr is not None:
        bc, lg = tr.boxcox, tr.levene
        passing = lg.passing
        rng = (f"{fmt(min(passing))} … {fmt(max(passing))} ({len(passing)} values)"
               if passing else "none")
        rows = [["Box–Cox (profile likelihood given the ANOVA model)", fmt(bc.lmbda, 4),
                 f"95 % interval {fmt(bc.ci[0], 4)} … {fmt(bc.ci[1], 4)}"],
                ["Levene grid (paper's criterion: every active factor passes)",
                 fmt(lg.lmbda, 4) if lg.lmbda is not None else "none",
                 f"passing λ: {rng}"],
                ["used", fmt(r.lmbda, 4), f"source: {r.lmbda_source}"],
                ["paper", _pv(paper.LAMBDA), "Levene criterion (§IV)"]]
        in_ci = bc.ci[0] <= paper.LAMBDA <= bc.ci[1]
        grid = lg.table
        near = grid.index[np.isclose(grid.index.to_numpy(dtype=float), paper.LAMBDA)]
        pass_paper = bool(grid.loc[near[0], "all_pass"]) if len(near) else None
        if math.isclose(r.lmbda, paper.LAMBDA, abs_tol=0.05):
            reading = f"same λ as the paper ({fmt(r.lmbda)})"
        else:
            reading = (f"λ differs: {fmt(r.lmbda, 4)} here ({r.lmbda_source}) vs "
                       f"{_pv(paper.LAMBDA)} in the paper; the paper's λ is "
                       f"{'inside' if in_ci else 'outside'} our Box–Cox 95 % interval"
                       + ("" if pass_paper is None else
                          f" and {'passes' if pass_paper else 'fails'} our Levene grid")
                       + (" — both are acceptable here; the criteria pick different points "
                          "of an acceptable range" if in_ci and pass_paper else
                          " — the variance structure of this plant's response differs from "
                          "the paper's"))
        doc.table(Table("Power transformation y* = y^λ", ["criterion", "λ", "detail"],
                        rows, reading, set()))

    # Table II
    ar = r.assumptions
    if ar is not None:
        rows = []
        for f, row in ar.levene.iterrows():
            pp = paper.TABLE_II.get(f)
            rows.append([f, paper.letter_of(f), fmt(row["statistic"], 5), _p(row["p"]),
                         fmt(row["p"] >= ar.alpha), _pv(pp["statistic"]) if pp else "—",
                         _pv(pp["p"]) if pp else "—"])
        ours_fail = [f for f, row in ar.levene.iterrows() if row["p"] < ar.alpha]
        reading = ("all active factors pass Levene after the transformation, as in the paper"
                   if not ours_fail else
                   f"after the transformation {_names(ours_fail)} still fail here (p < "
                   f"{fmt(ar.alpha)}); all pass in the paper")
        doc.table(Table(f"Table II — Levene's test of the transformed response "
                        f"(λ = {fmt(r.lmbda, 4)} here, {_pv(paper.LAMBDA)} in the paper)",
                        ["factor", "code", "statistic", "p", "passes", "paper statistic",
                         "paper p"], rows, reading, {5, 6}))

    # Table III
    if r.anova is not None:
        t3 = r.anova.table
        order = list(t3.index)
        extra = [t for t in paper.TABLE_III if t not in order]
        order = [t for t in order if t not in ("Error", "Total")] + extra
        order = [t for t in order if t not in ("Error", "Total")] + ["Error", "Total"]
        rows = []
        for t in order:
            pp = paper.TABLE_III.get(t, {})
            ours = t3.loc[t] if t in t3.index else None

            def g(col, ours=ours):
                return None if ours is None else ours[col]
            rows.append([t, paper.letter_of(t) if t not in ("Error", "Total") else "",
                         fmt(g("SS")), fmt(g("DoF")), fmt(g("MS")), fmt(g("F"), 4),
                         _p(g("p")), _pv(pp.get("SS")), _pv(pp.get("DoF")),
                         _pv(pp.get("F")), _pv(pp.get("p")) if "p" in pp else ""])
        sig = set(r.significant_terms)
        paper_sig = [t for t in paper.ACTIVE_EFFECTS if set(t.split(":")) <= set(r.config.factors)]
        if sig == set(paper_sig):
            reading = f"same significant terms as the paper: {_names(r.significant_terms)}"
        else:
            reading = (f"significant terms differ: here {_names(r.significant_terms)}, paper "
                       f"{_names(paper_sig)}")
        terms = [t for t in t3.index if t not in ("Error", "Total")]
        rank = sorted(terms, key=lambda t: -t3.loc[t, "F"])
        prank = sorted([t for t in paper_sig], key=lambda t: -paper.TABLE_III[t]["F"])
        reading += (f"; F ranks {' > '.join(paper.letter_of(t) for t in rank[:4])} here, "
                    f"{' > '.join(paper.letter_of(t) for t in prank)} in the paper; SS are in "
                    f"{_lambda_unit(r.lmbda)} here and (pu·s)^−1.3 in the paper, so only F "
                    "and p compare")
        unit = _lambda_unit(r.lmbda)
        doc.table(Table(f"Table III — ANOVA of the transformed response y* [{unit}] (SS, MS "
                        f"in [{unit}]²; error DoF {int(t3.loc['Error', 'DoF'])}; "
                        f"R² = {fmt(r.anova.r2, 4)})",
                        ["source", "code", "SS", "DoF", "MS", "F", "p", "paper SS",
                         "paper DoF", "paper F", "paper p"], rows, reading, {7, 8, 9, 10}))
        if ar is not None:
            rows = [["Shapiro–Wilk (normality)", fmt(ar.shapiro.statistic, 4),
                     _p(ar.shapiro.p), fmt(ar.shapiro.passes(ar.alpha)),
                     _pv(paper.SHAPIRO_WILK_P)],
                    ["Durbin–Watson (independence, exact p)",
                     fmt(ar.durbin_watson.statistic, 4), _p(ar.durbin_watson.p),
                     fmt(ar.durbin_watson.passes(ar.alpha)), "“confirmed”"],
                    ["runs test (independence)", fmt(ar.runs.statistic, 4), _p(ar.runs.p),
                     fmt(ar.runs.passes(ar.alpha)), "“confirmed”"]]
            normal_ok = ar.shapiro.passes(ar.alpha)
            indep_ok = ar.durbin_watson.passes(ar.alpha) and ar.runs.passes(ar.alpha)
            reading = ("normality " + ("not rejected, as in the paper" if normal_ok else
                                       "rejected here, not in the paper")
                       + f" (p = {_p(ar.shapiro.p)} vs {_pv(paper.SHAPIRO_WILK_P)}); "
                       + "independence " + ("not rejected, as in the paper" if indep_ok else
                                            "rejected by at least one test here, "
                                            "confirmed in the paper"))
            doc.table(Table("Residual checks of the screening ANOVA",
                            ["test", "statistic", "p", "passes", "paper p"], rows, reading,
                            {4}))
    if "screening_residuals.png" in figs:
        doc.fig("screening_residuals.png", "Residuals of the screening ANOVA: normal Q-Q, "
                f"against fitted values and against run order, in {_lambda_unit(r.lmbda)} "
                f"(seed {r.config.seed})")
    doc.p(f"Significant factors carried to the response surface: "
          f"{_names(r.significant_factors)} (paper: {_names(paper.SIGNIFICANT_FACTORS)}).")


def _coef_rows(fit, with_paper: bool):
    rows = []
    for term, row in fit.coef_table.iterrows():
        pp = paper.TABLE_VI.get(term) if with_paper else None
        rows.append([term, fmt(row["coef"]), fmt(row["lower"]), fmt(row["upper"]),
                     fmt(row["t"], 4), _p(row["p"])]
                    + ([_pv(pp["coef"]), _pv(pp["lower"]), _pv(pp["upper"]), _pv(pp["t"]),
                        _pv(pp["p"])] if pp else (["—"] * 5 if with_paper else [])))
    return rows


def _anova_rows(fit, with_paper: bool):
    rows = []
    for src, row in fit.anova.iterrows():
        pp = paper.TABLE_V.get(src, {}) if with_paper else None
        rows.append([src, fmt(row["SS"]), fmt(row["DoF"]), fmt(row["MS"]), fmt(row["F"], 4),
                     _p(row["p"])]
                    + ([_pv(pp.get("SS")), _pv(pp.get("DoF")), _pv(pp.get("MS")),
                        _pv(pp.get("F")), _pv(pp.get("p"))] if with_paper else []))
    return rows


def _section_surface(doc: _Doc, r: ExperimentResults, figs: dict[str, Path]):
    factors = _rsm_factors(r)
    c = r.config
    doc.h(2, f"Response surface: 3^{len(factors)} factorial ({len(r.rsm_data)} runs, "
             f"{c.replicates} per point)")
    rows, same = [], True
    for f in factors:
        levels = sorted(r.rsm_data[f].unique())
        p = paper.TABLE_IV.get(f)
        rows.append([f, *[fmt(v) for v in levels],
                     *([_pv(p["low"]), _pv(p["medium"]), _pv(p["high"])] if p else ["—"] * 3)])
        same &= p is not None and np.allclose(levels, [p["low"], p["medium"], p["high"]])
    same &= set(factors) == set(paper.TABLE_IV)
    reading = ("same factors and levels as the paper" if same else
               f"factors here {', '.join(factors)}, paper {', '.join(paper.TABLE_IV)}"
               + ("; the levels of the common factors agree" if all(
                   np.allclose(sorted(r.rsm_data[f].unique()), list(paper.TABLE_IV[f].values()))
                   for f in factors if f in paper.TABLE_IV) else "; levels differ"))
    doc.table(Table(f"Table IV — factor levels of the 3^{len(factors)} experiment [pu] "
                    "(the other factors at their normal values)",
                    ["factor", "low", "medium", "high", "paper low", "paper medium",
                     "paper high"], rows, reading, {4, 5, 6}))

    eq21 = r.rsm_fits.get("paper eq. (21)")
    if eq21 is not None:
        rows = []
        signs = 0
        for term, val in eq21.coefficients.items():
            pv = paper.EQ22_COEFFICIENTS.get(term)
            rows.append([term, fmt(val), fmt(pv), fmt(val / pv, 4) if pv else ""])
            signs += pv is not None and np.sign(val) == np.sign(pv)
        reading = (f"signs agree for {signs} of {len(paper.EQ22_COEFFICIENTS)} coefficients; "
                   "the magnitudes follow this plant's objective, not the paper's")
        doc.table(Table(f"Eq. (22) — least-squares coefficients of the paper's model form "
                        f"(21) `{paper.EQ21_FORMULA}` (y = f [{PU_S}], gains in pu)",
                        ["term", "coefficient here", "paper eq. (22)", "ratio"], rows,
                        reading, {2}))
        model_p = eq21.anova.loc["Model", "p"]
        verdict = "significant" if model_p < c.alpha else "not significant"
        both = model_p < c.alpha  # the paper's model is significant (p = 0.0005)
        reading = (f"the eq. (21) model is {verdict} here (p = {_p(model_p)})"
                   + (" as in the paper" if both else ", significant in the paper")
                   + f" (p = {_pv(paper.TABLE_V['Model']['p'])}); R² = {fmt(eq21.r2, 4)} here vs "
                   f"{fmt(paper.TABLE_V['Model']['SS'] / paper.TABLE_V['Total']['SS'], 3)} "
                   "in the paper")
        if eq21.lack_of_fit is not None:
            reading += f"; lack of fit p = {_p(eq21.lack_of_fit.p)} here"
        doc.table(Table(f"Table V — regression ANOVA of the eq. (21) model (SS in "
                        f"({PU_S})²)", ["source", "SS", "DoF", "MS", "F", "p", "paper SS",
                                        "paper DoF", "paper MS", "paper F", "paper p"],
                        _anova_rows(eq21, True), reading, {6, 7, 8, 9, 10}))
        nsig = [t for t, p_ in eq21.coef_table["p"].items() if p_ < c.alpha]
        reading = (f"{len(nsig)} of {len(eq21.coef_table)} terms significant at α = "
                   f"{fmt(c.alpha)} here ({', '.join(nsig) or 'none'}); all "
                   f"{len(paper.TABLE_VI)} in the paper")
        doc.table(Table(f"Table VI — coefficients of the eq. (21) model with 95 % bounds "
                        f"(y in {PU_S}, gains in pu)",
                        ["term", "coefficient", "lower 95 %", "upper 95 %", "t", "p",
                         "paper coef.", "paper lower", "paper upper", "paper t", "paper p"],
                        _coef_rows(eq21, True), reading, {6, 7, 8, 9, 10}))
    else:
        doc.p("The paper's eq. (21) needs KA2 and KA1 among the response-surface factors; "
              "it was not fitted here, so eq. (22) and Tables V–VI have no counterpart.")

    chosen = r.rsm_fits[r.rsm_model]
    doc.h(3, f"Model used for the optimum: {r.rsm_model}")
    doc.p(f"`{chosen.formula}`; R² = {fmt(chosen.r2, 4)}, adjusted R² = "
          f"{fmt(chosen.adj_r2, 4)}. The paper used eq. (21) after trying models with R2 "
          "(none significant).")
    if r.rsm_model != "paper eq. (21)":
        doc.table(Table(f"Regression ANOVA of the {r.rsm_model} model", ["source", "SS",
                        "DoF", "MS", "F", "p"], _anova_rows(chosen, False)))
        doc.table(Table(f"Coefficients of the {r.rsm_model} model with "
                        f"{fmt(100 * (1 - chosen.alpha))} % bounds",
                        ["term", "coefficient", "lower", "upper", "t", "p"],
                        _coef_rows(chosen, False)))
    if chosen.lack_of_fit is not None:
        lt = chosen.lack_of_fit.table
        doc.table(Table("Lack-of-fit test (replicated design points)",
                        ["source", "SS", "DoF", "MS", "F", "p"],
                        [[s, fmt(row["SS"]), fmt(row["DoF"]), fmt(row["MS"]),
                          fmt(row["F"], 4), _p(row["p"])] for s, row in lt.iterrows()],
                        "lack of fit " + ("significant" if chosen.lack_of_fit.p < c.alpha
                                          else "not significant")
                        + f" (p = {_p(chosen.lack_of_fit.p)})"))
    if r.rsm_search is not None:
        tried = r.rsm_search.tried
        rows = [[str(step), row["formula"], str(row["n_terms"]), fmt(row["adj_r2"], 4),
                 str(row["worst_term"]), _p(row["worst_p"]),
                 str(row["removed"]) if isinstance(row["removed"], str) else "—"]
                for step, row in tried.iterrows()]
        doc.table(Table("Model search (hierarchical backward elimination at α)",
                        ["step", "formula", "terms", "adj. R²", "least significant",
                         "its p", "removed"], rows))
    can = r.canonical
    if can is not None:
        inside = all(c.factors[n].low <= v <= c.factors[n].high
                     for n, v in can.stationary_point.items() if n in c.factors)
        rows = [[n, fmt(v), f"{fmt(c.factors[n].low)} … {fmt(c.factors[n].high)}"
                 if n in c.factors else ""] for n, v in can.stationary_point.items()]
        doc.table(Table("Canonical analysis of the full quadratic: stationary point [pu]",
                        ["factor", "stationary point", "region"], rows,
                        f"the stationary point is a {can.nature} "
                        f"({'inside' if inside else 'outside'} the region), predicted f = "
                        f"{fmt(can.y_stationary)} {PU_S}; eigenvalues of B: "
                        + ", ".join(fmt(e, 4) for e in can.eigenvalues)))
    if "rsm_contour.png" in figs:
        doc.fig("rsm_contour.png", f"Fitted surface ({r.rsm_model}) over "
                f"{' and '.join(_surface_axes(r))} [pu], others at the optimum or normal values; "
                f"design points and the optimum marked; f in {PU_S} (seed {c.seed})")
    if r.follow_up is not None:
        _section_follow_up(doc, r)
    _section_optimum(doc, r)


def _section_follow_up(doc: _Doc, r: ExperimentResults):
    """Sequential mode: the follow-up design around the first optimum, and where it led."""
    f, c = r.follow_up, r.config
    doc.h(3, f"Sequential follow-up: 3^{len(f.region)} design around the first optimum "
             f"({len(r.follow_up_data)} runs)")
    rows = [[n, f"{fmt(c.factors[n].low)} … {fmt(c.factors[n].high)}",
             r.optimum.on_bound.get(n) or "", fmt(r.optimum.x.get(n)),
             f"{fmt(lo)} … {fmt(hi)}",
             fmt(f.optimum.x[n]) if n in f.optimum.x else "normal (not in the model)"]
            for n, (lo, hi) in f.region.items()]
    fit = f.fits[f.chosen]
    doc.table(Table(
        "Follow-up region and optimum [pu]",
        ["factor", "first region", "first optimum on", "first optimum", "follow-up region",
         "follow-up optimum"], rows,
        f"the first optimum sat on the boundary; the follow-up ({f.chosen}: {fit.formula}, "
        f"R² {fmt(fit.r2, 4)}) predicts f = {fmt(f.optimum.y)} {PU_S} at its optimum against "
        f"{fmt(r.optimum.y)} {PU_S} for the first; the follow-up optimum is the one validated "
        f"(seed {c.seed})"))


def _paper_eq22_optimum():
    from doe_tuner.rsm import PolynomialSurface, optimize_surface

    surface = PolynomialSurface(paper.EQ22_COEFFICIENTS)
    return optimize_surface(surface, {"KA2": (25.0, 500.0), "KA1": (25.0, 500.0)}, seed=0)


def _section_optimum(doc: _Doc, r: ExperimentResults):
    o = r.optimum if r.follow_up is None else r.follow_up.optimum  # the one validated
    if o is None:
        return
    model = r.rsm_model if r.follow_up is None else f"follow-up {r.follow_up.chosen}"
    c = r.config
    rows, parts = [], []
    for name, v in r.optimum_parameters.items():
        normal = c.factors[name].normal if name in c.factors else None
        pv = paper.TABLE_VII.get(name)
        bound = o.on_bound.get(name)
        rows.append([name, fmt(v), bound or ("" if name in o.on_bound else "normal"),
                     fmt(normal), fmt(pv)])
        if pv is not None and name in o.on_bound and name in c.factors:
            span = c.factors[name].high - c.factors[name].low
            parts.append(f"{name} {fmt(v, 4)} vs {fmt(pv)} ({fmt(100 * (v - pv) / span, 2)} % "
                         "of the range)")
    reading = "optimum here vs paper: " + ("; ".join(parts) if parts else "no common factor")
    hit = [n for n, b in o.on_bound.items() if b]
    if hit:
        reading += f"; on the region's boundary: {', '.join(f'{n} ({o.on_bound[n]})' for n in hit)}"
    doc.table(Table(f"Table VII — optimal controller parameters [pu] ({model})",
                    ["parameter", "optimum here", "bound / origin", "normal", "paper"],
                    rows, reading, {4}))
    pi = o.prediction_interval
    text = (f"Predicted f at the optimum: {fmt(o.y)} {PU_S}"
            + (f", {fmt(100 * (1 - o.alpha))} % prediction interval {fmt(pi[0])} … "
               f"{fmt(pi[1])}" if pi else "") + ".")
    try:
        p22 = _paper_eq22_optimum()
        text += (f" Check of the paper: its eq. (22) minimised over 25 ≤ KA2, KA1 ≤ 500 gives "
                 f"KA2 = {fmt(p22.x['KA2'])}, KA1 = {fmt(p22.x['KA1'])} (Table VII: "
                 f"{_pv(paper.TABLE_VII['KA2'])}, {_pv(paper.TABLE_VII['KA1'])}), f = "
                 f"{fmt(p22.y)} {PU_S}.")
    except Exception as exc:  # noqa: BLE001 - a check, never a reason to lose the report
        text += f" (eq. (22) check failed: {exc})"
    doc.p(text)


def _crn_pairing(r: ExperimentResults) -> str:
    """With common random numbers the i-th optimum and normal runs share a load
    realisation: how much the pairing lowers the noise of the comparison."""
    a, b = r.validation_optimum, r.validation_normal
    if not r.config.common_random_numbers or len(a) != len(b) or len(a) < 2:
        return ""
    if any(x.spec.seed != y.spec.seed for x, y in zip(a, b, strict=True)):
        return ""
    from scipy import stats

    xa = np.array([o.objective for o in a])
    xb = np.array([o.objective for o in b])
    d = xa - xb
    sd_pair = float(d.std(ddof=1))
    sd_indep = float(np.sqrt(xa.var(ddof=1) + xb.var(ddof=1)))
    paired = stats.ttest_rel(xa, xb, alternative="less")
    cut = 100 * (1 - sd_pair / sd_indep) if sd_indep > 0 else float("nan")
    return (f"**Common random numbers.** The optimum and normal runs pair up by load "
            f"realisation: sd of the paired differences {fmt(sd_pair)} {PU_S} against "
            f"{fmt(sd_indep)} {PU_S} for independent runs, i.e. the pairing lowers the noise "
            f"of the comparison by {fmt(cut, 3)} % (variance by "
            f"{fmt(100 * (1 - (sd_pair / sd_indep) ** 2), 3)} %); the paired t-test gives "
            f"t = {fmt(float(paired.statistic), 4)}, one-sided p = {_p(float(paired.pvalue))} "
            "(Table VIII keeps the paper's two-sample test).")


def _section_validation(doc: _Doc, r: ExperimentResults, figs: dict[str, Path]):
    t = r.ttest
    doc.h(2, f"Validation: {t.n_a} runs at the optimum, {t.n_b} at the normal parameters")
    pp = paper.TABLE_VIII
    improvement = 100 * (t.mean_b - t.mean_a) / t.mean_b if t.mean_b else float("nan")
    rows = [["t (optimum − normal)", fmt(t.t, 5), f"{_pv(pp['t'])} (normal − optimum)"],
            ["degrees of freedom", fmt(t.dof, 4),
             f"{pp['n_a'] + pp['n_b'] - 2} (pooled, {pp['n_a']} + {pp['n_b']})"],
            ["p (one-sided, H1: optimum lower)", _p(t.p), _pv(pp["p"])],
            ["α", fmt(t.alpha), _pv(pp["alpha"])],
            ["method", f"{t.method} (Levene p = {_p(t.levene_p)})", "pooled"],
            ["conclusion", "H0 rejected" if t.reject else "H0 not rejected", pp["conclusion"]],
            [f"mean f at optimum [{PU_S}]", f"{fmt(t.mean_a)} ± {fmt(t.sd_a)}", "—"],
            [f"mean f at normal [{PU_S}]", f"{fmt(t.mean_b)} ± {fmt(t.sd_b)}", "—"],
            [f"difference [{PU_S}] ({fmt(100 * (1 - t.alpha))} % upper bound)",
             f"{fmt(t.diff)} (≤ {fmt(t.ci[1])})", "—"],
            ["improvement of the mean", f"{fmt(improvement, 3)} %", "—"],
            ["Hedges' g", fmt(t.hedges_g, 3), "—"]]
    same = t.reject == (pp["conclusion"] == "H0 rejected")
    reading = ((f"same conclusion as the paper (H0 {'rejected' if t.reject else 'not rejected'})"
                if same else "conclusion differs from the paper")
               + f"; |t| = {fmt(abs(t.t), 4)} here vs {_pv(pp['t'])} (the paper's t has the "
               f"opposite sign convention); mean objective {fmt(improvement, 3)} % lower at "
               "the optimum")
    doc.table(Table("Table VIII — hypothesis test for the difference of means",
                    ["quantity", "here", "paper"], rows, reading, {2}))
    crn = _crn_pairing(r)
    if crn:
        doc.p(crn)
    bus = r.config.trace_bus
    for name, what in (("fig5_validation_traces.png", "Fig. 5 — observations"),
                       ("fig6_validation_mean.png", "Fig. 6 — average")):
        if name in figs:
            doc.fig(name, f"{what} of the bus-{bus} (slack) terminal voltage [pu] against "
                    f"time [s], normal and optimum parameters (seed {r.config.seed})")
    if "validation_objective.png" in figs:
        doc.fig("validation_objective.png", f"Objective f [{PU_S}] at both parameter sets "
                f"(box and runs; seed {r.config.seed})")


# ------------------------------------------------------------------ rendering

def _md_cell(s: str) -> str:
    """A table cell: pipes and asterisks escaped (formulas hold ``**``)."""
    return str(s).replace("|", "\\|").replace("*", "\\*").replace("\n", " ")


def _render_md(doc: _Doc) -> str:
    out = []
    for b in doc.blocks:
        kind = b[0]
        if kind == "h":
            out.append("#" * b[1] + " " + b[2])
        elif kind == "p":
            out.append(b[1])
        elif kind == "ul":
            out.append("\n".join(f"- {i}" for i in b[1]))
        elif kind == "table":
            t: Table = b[1]
            lines = [f"**{t.caption}**", ""]
            lines.append("| " + " | ".join(_md_cell(h) for h in t.header) + " |")
            lines.append("|" + "|".join("---" for _ in t.header) + "|")
            lines += ["| " + " | ".join(_md_cell(c) for c in row) + " |" for row in t.rows]
            if t.reading:
                lines += ["", f"*Reading:* {t.reading}"]
            out.append("\n".join(lines))
        elif kind == "fig":
            out.append(f"![{b[2]}]({b[1]})\n\n*{b[2]}*")
    return "\n\n".join(out) + "\n"


def _inline_html(text: str) -> str:
    """Escape, then the two markdown marks the report uses: `code` and **bold**
    (code first, so a formula's ``**`` stays literal)."""
    out = []
    for i, piece in enumerate(re.split(r"`([^`]*)`", str(text))):
        if i % 2:
            out.append(f"<code>{html.escape(piece, quote=False)}</code>")
        else:
            out.append(re.sub(r"\*\*(.+?)\*\*", r"<b>\1</b>", html.escape(piece, quote=False)))
    return "".join(out)


CSS = """
body { font-family: -apple-system, "Segoe UI", Helvetica, Arial, sans-serif; max-width: 72em;
       margin: 2em auto; padding: 0 1em; color: #222; line-height: 1.4; }
h1 { border-bottom: 2px solid #444; } h2 { border-bottom: 1px solid #bbb; margin-top: 2em; }
table { border-collapse: collapse; margin: 0.6em 0; font-size: 0.88em; }
th, td { border: 1px solid #bbb; padding: 0.2em 0.5em; text-align: right; }
th { background: #eee; } td:first-child, th:first-child { text-align: left; }
td.paper, th.paper { background: #f3f0e6; }
caption { font-weight: bold; text-align: left; padding: 0.3em 0; }
p.reading { font-style: italic; margin-top: 0; }
figure { margin: 1em 0; } figure img { max-width: 100%; border: 1px solid #ddd; }
figcaption { font-size: 0.9em; color: #444; }
code { background: #f4f4f4; padding: 0 0.2em; }
"""


def _render_html(doc: _Doc, out_dir: Path, title: str) -> str:
    parts = ["<!DOCTYPE html>", "<html lang=\"en\">", "<head>", "<meta charset=\"utf-8\">",
             f"<title>{html.escape(title)}</title>", f"<style>{CSS}</style>", "</head>",
             "<body>"]
    for b in doc.blocks:
        kind = b[0]
        if kind == "h":
            parts.append(f"<h{b[1]}>{_inline_html(b[2])}</h{b[1]}>")
        elif kind == "p":
            parts.append(f"<p>{_inline_html(b[1])}</p>")
        elif kind == "ul":
            parts.append("<ul>" + "".join(f"<li>{_inline_html(i)}</li>" for i in b[1])
                         + "</ul>")
        elif kind == "table":
            t: Table = b[1]

            def cls(j, t=t):
                return ' class="paper"' if j in t.paper_cols else ""
            rows = ["<tr>" + "".join(f"<th{cls(j)}>{html.escape(h)}</th>"
                                     for j, h in enumerate(t.header)) + "</tr>"]
            rows += ["<tr>" + "".join(f"<td{cls(j)}>{html.escape(str(c), quote=False)}</td>"
                                      for j, c in enumerate(row)) + "</tr>" for row in t.rows]
            parts.append(f"<table><caption>{_inline_html(t.caption)}</caption>"
                         + "".join(rows) + "</table>")
            if t.reading:
                parts.append(f"<p class=\"reading\">Reading: {_inline_html(t.reading)}</p>")
        elif kind == "fig":
            data = base64.b64encode((out_dir / b[1]).read_bytes()).decode("ascii")
            cap = html.escape(b[2])
            parts.append(f"<figure><img alt=\"{cap}\" src=\"data:image/png;base64,{data}\">"
                         f"<figcaption>{cap}</figcaption></figure>")
    parts += ["</body>", "</html>"]
    return "\n".join(parts) + "\n"


# ------------------------------------------------------------------ entry points

def summary_lines(results: ExperimentResults) -> list[str]:
    """The headline results as short lines (for the top of the report or a terminal)."""
    r = results
    lines = []
    if r.screening is not None:
        lines.append(f"Screening: active effects {_names(r.screening.active)}; significant "
                     f"factors {_names(r.significant_factors)}; λ = {fmt(r.lmbda, 4)} "
                     f"({r.lmbda_source}).")
    if r.optimum is not None:
        changed = {k: v for k, v in r.optimum_parameters.items()
                   if k in r.config.factors and v != r.config.factors[k].normal}
        optimum, model = r.optimum, r.rsm_model
        if r.follow_up is not None:
            optimum, model = r.follow_up.optimum, f"follow-up {r.follow_up.chosen}"
        lines.append("Optimum (" + model + "): " + ", ".join(
            f"{k} = {fmt(v, 5)} pu" for k, v in changed.items())
                     + f"; predicted f = {fmt(optimum.y)} {PU_S}.")
    t = r.ttest
    if t is not None:
        imp = 100 * (t.mean_b - t.mean_a) / t.mean_b if t.mean_b else float("nan")
        lines.append(f"Validation: mean f {fmt(t.mean_b)} → {fmt(t.mean_a)} {PU_S} "
                     f"({fmt(imp, 3)} % lower at the optimum), t = {fmt(t.t, 4)}, one-sided "
                     f"p = {_p(t.p)}: H0 {'rejected' if t.reject else 'not rejected'}.")
    return lines


def write_report(results: ExperimentResults, out_dir, *, versions: Mapping | None = None,
                 mcap_path=None, log: Callable[[str], None] = print,
                 results_json: bool = True) -> dict[str, Path]:
    """Write ``report.md``, ``report.html``, the figures and (with ``results_json``)
    ``results.json`` into ``out_dir``; returns file name -> path of everything written.

    ``versions``: software name -> version (shown, and stored in results.json);
    ``mcap_path``: the recording, named in the report. Partial results (a phase skipped)
    give a shorter report; the notes say what is missing and why.
    """
    r = results
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written: dict[str, Path] = {}
    notes = list(r.notes)

    def figure(name: str, build: Callable[[], Figure | None]):
        try:
            fig = build()
        except Exception as exc:  # noqa: BLE001 - a figure must not cost the whole report
            notes.append(f"figure {name} could not be drawn: {exc}")
            return
        if fig is None:
            return
        written[name] = _save(fig, out / name)

    if r.screening is not None:
        figure("fig4_normal_effects.png", lambda: _effects_figure(r, False))
        figure("fig4_halfnormal_effects.png", lambda: _effects_figure(r, True))
    if r.anova is not None:
        figure("screening_residuals.png", lambda: _residuals_figure(r))
    if r.rsm_data is not None and r.optimum is not None and r.rsm_model in r.rsm_fits:
        figure("rsm_contour.png", lambda: _surface_figure(r))
    if r.validation_optimum or r.validation_normal:
        traced = any(o.traces.get("vt") for o in r.validation_optimum + r.validation_normal)
        if traced:
            figure("fig5_validation_traces.png", lambda: _traces_figure(r, False))
            figure("fig6_validation_mean.png", lambda: _traces_figure(r, True))
        else:
            notes.append(f"the validation runs carry no voltage trace of bus "
                         f"{r.config.trace_bus}: Figs. 5 and 6 are not drawn")
        figure("validation_objective.png", lambda: _objective_figure(r))

    if results_json:  # first: the numbers survive whatever happens to the prose
        written["results.json"] = write_results_json(r, out / "results.json",
                                                     versions=dict(versions or {}) or None)
    doc = _Doc(seed=r.config.seed)
    title = f"Controller tuning by ANOVA and response surfaces — {r.config.case}"
    doc.h(1, title)
    doc.p(f"The method of {paper.PAPER}, run on this project's plant; each table of the paper "
          "is shown beside the values computed here (shaded columns in the HTML), with a "
          "one-line reading of where and why they differ. Configuration: "
          f"`{r.config.source}`; base seed {r.config.seed}.")

    def section(name: str, write: Callable[[], None]):
        try:
            write()
        except Exception as exc:  # noqa: BLE001 - one bad section must not lose the report
            notes.append(f"the {name} section could not be written: "
                         f"{type(exc).__name__}: {exc}")
            log(f"report: {notes[-1]}")

    section("summary", lambda: doc.ul(summary_lines(r)) if r.screening is not None else None)
    section("plan", lambda: _section_plan(doc, r, versions, mcap_path))
    doc.h(2, "Design factors")
    section("Table I", lambda: _section_table1(doc, r))
    if r.screening is not None:
        section("screening", lambda: _section_screening(doc, r, written))
    else:
        notes.append("no screening results: the report has no analysis sections")
    if r.rsm_data is not None and r.rsm_fits:
        section("response-surface", lambda: _section_surface(doc, r, written))
    else:
        notes.append("no response-surface phase: Tables IV–VII have no counterpart here")
    if r.ttest is not None:
        section("validation", lambda: _section_validation(doc, r, written))
    else:
        notes.append("no validation phase: Table VIII and Figs. 5–6 have no counterpart here")
    doc.h(2, "Notes")
    notes.append("the screening runs are analysed in the order of the plan (standard order, "
                 "not randomised); the residual-independence checks use that order")
    notes.append("the transformation is applied as sign(λ)·y^λ, which keeps the order of "
                 "the responses and has the same SS, F and p as the paper's y^λ")
    doc.ul(notes)
    doc.h(2, "Files")
    listing = [f"`{n}` — {FIGURES[n]}" for n in written if n in FIGURES]
    if results_json:
        listing.append("`results.json` — every number of this report, machine-readable")
    if mcap_path:
        listing.append(f"`{Path(mcap_path).name}` — the recording of the experiment")
    doc.ul(listing)

    md = out / "report.md"
    md.write_text(_render_md(doc), encoding="utf-8")
    written["report.md"] = md
    page = out / "report.html"
    page.write_text(_render_html(doc, out, title), encoding="utf-8")
    written["report.html"] = page
    log(f"report written: {md} and {page.name}, {sum(n in FIGURES for n in written)} "
        "figure(s)" + (", results.json" if results_json else ""))
    return written
