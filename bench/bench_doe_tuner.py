"""Benchmark of doe_tuner on the paper's sizes (``python bench/bench_doe_tuner.py``).

Screening of a 2^7 (127 effects, Lenth, ANOVA of D, E, F, DE, assumption checks with the
exact Durbin–Watson p-value), the two transformation criteria, the eq. (21) fit on a 3^3
with the model search, and the eq. (22) optimisation. Synthetic responses, seeded.
"""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

from timing import best_of  # noqa: E402

import doe_tuner as dt  # noqa: E402

FACTORS = {"KA8": (25, 500), "KA6": (25, 500), "KA3": (25, 500), "KA2": (25, 500),
           "KA1": (25, 500), "R2": (0.02, 0.1), "R1": (0.02, 0.1)}
EQ22 = {"Intercept": 0.0518, "KA2": -4.5868e-5, "KA1": -1.4479e-4,
        "I(KA1**2)": 1.6678e-7, "I(KA2**2*KA1)": 1.8613e-10}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="timing repeats (best is reported)")
    args = ap.parse_args(argv)
    rng = np.random.default_rng(0)
    design = dt.full_factorial_2k(FACTORS)
    c = design.coded
    runs = design.natural
    runs["f"] = np.exp(np.log(0.03) - 0.15 * c["KA2"] - 0.6 * c["KA1"] - 0.17 * c["R2"]
                       + rng.normal(0, 0.08, 128))
    terms = ["KA2", "KA1", "R2", "KA2:KA1"]
    used = ["KA2", "KA1", "R2"]

    def screening():
        res = dt.screen(runs, "f", list(FACTORS), criterion="sme")
        an = dt.factorial_anova(runs, "f", terms, list(FACTORS))
        dt.check_assumptions(runs, "f", used, an.residuals, an.model.model.exog)
        return res

    def transformation():
        return dt.choose_transformation(runs, "f", terms, list(FACTORS), levene_factors=used)

    d3 = dt.full_factorial_3k({"KA2": (25, 500), "KA1": (25, 500), "R2": (0.02, 0.1)}).natural
    d3["y"] = dt.PolynomialSurface(EQ22).predict(d3) + rng.normal(0, 0.002, 27)

    def surface():
        dt.search_models(d3, "y", ["KA2", "KA1", "R2"])
        return dt.fit_response_surface(d3, "y ~ KA2 + KA1 + I(KA1**2) + I(KA2**2*KA1)")

    def optimum():
        return dt.optimize_surface(dt.PolynomialSurface(EQ22),
                                   {"KA2": (25, 500), "KA1": (25, 500)})

    for name, fn in [("screening 2^7 + ANOVA + assumptions", screening),
                     ("transformation (Box-Cox + Levene grid)", transformation),
                     ("model search + eq. (21) fit on 3^3", surface),
                     ("eq. (22) optimisation", optimum)]:
        t, out = best_of(fn, args.repeat)
        print(f"{name:42s} {t * 1000:8.1f} ms")
    opt = optimum()
    print(f"eq. (22) optimum: KA2 = {opt.x['KA2']:.4f}, KA1 = {opt.x['KA1']:.4f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
