"""The paper's five claims, tested on a board's result files: paired differences and a verdict each.

Each claim is one or more pairings of table rows (``better − worse`` in the paper's direction). A
pairing's differences come from the bootstrap replicates the two results store
(:func:`benchmark.results.replicates.paired_difference`, the numbers ``compare`` gives), so the
verdict needs result files only. A pairing **reproduces** the claim when the 95 % interval of its
Col or col AUROC difference lies above 0 and neither lies below; it **reverses** it in the mirror
case; ``mixed`` when one lies above and the other below; ``not shown`` when both hold 0. A claim
takes its pairings' verdict when they agree and is ``mixed`` otherwise (``missing`` while a row
has no result or two results cannot be paired). F1@4 is shown, not judged.
"""
from __future__ import annotations

import csv
import io
from collections.abc import Mapping
from dataclasses import dataclass

from benchmark.metrics import metric_info
from benchmark.results.formats import UNDEFINED, digits, tex_escape
from benchmark.results.replicates import PairedDifference, paired_difference, pairing_problem
from benchmark.results.schema import ResultRecord

#: The metrics a verdict reads, and those a claims table shows.
VERDICT_METRICS: tuple[str, ...] = ("col_acc", "col_auroc")
SHOWN_METRICS: tuple[str, ...] = ("col_acc", "col_auroc", "f1@4")
REPRODUCED, REVERSED, MIXED, NOT_SHOWN, ABSENT = "reproduced", "reversed", "mixed", "not shown", "missing"


@dataclass(frozen=True, kw_only=True)
class Pairing:
    """``better − worse``: two row keys (``name-views-modality-map``) the paper ranks this way."""

    better: str
    worse: str

    @property
    def text(self) -> str:
        return f"{self.better} − {self.worse}"


@dataclass(frozen=True, kw_only=True)
class Claim:
    name: str
    pairings: tuple[Pairing, ...]


def _pair(better: str, worse: str) -> Pairing:
    return Pairing(better=better, worse=worse)


FULL, FULL_NOMAP = "copilot_4d_stv_full-all-rgb-map", "copilot_4d_stv_full-all-rgb-nomap"
ROOT, ROOT_NOMAP = "copilot_3d_st-root-rgb-map", "copilot_3d_st-root-rgb-nomap"
#: The paper's claims (Sections 5.1-5.2, Tables 1-2), each as the pairings of rows its tables compare.
CLAIMS: tuple[Claim, ...] = (
    Claim(name="Depth > RGB", pairings=(_pair("copilot_4d_stv_full-all-depth-map", FULL),)),
    Claim(name="Maps help", pairings=(_pair(FULL, FULL_NOMAP), _pair(ROOT, ROOT_NOMAP))),
    Claim(name="All views > root", pairings=(_pair(FULL, ROOT), _pair(FULL_NOMAP, ROOT_NOMAP))),
    Claim(name="4D full > 4D divided and > late fusion",
          pairings=(_pair(FULL, "copilot_4d_stv_div-all-rgb-map"), _pair(FULL, "copilot_3d_st-all-rgb-map"))),
    Claim(name="Transformer > Time2Col",
          pairings=(_pair(FULL, "time2col-root-rgb-map"), _pair(ROOT, "time2col-root-rgb-map"))),
)


@dataclass(frozen=True, kw_only=True)
class PairingResult:
    pairing: Pairing
    #: Per shown metric: the paired difference, or None (a row missing, or the two unpaired).
    diffs: dict[str, PairedDifference | None]
    verdict: str


@dataclass(frozen=True, kw_only=True)
class ClaimResult:
    claim: Claim
    pairings: tuple[PairingResult, ...]
    verdict: str


def pairing_verdict(diffs: Mapping[str, PairedDifference | None]) -> str:
    judged = [diffs.get(m) for m in VERDICT_METRICS]
    if any(d is None for d in judged):
        return ABSENT
    above = any(d.ci_low > 0 for d in judged if d is not None)
    below = any(d.ci_high < 0 for d in judged if d is not None)
    return MIXED if above and below else REPRODUCED if above else REVERSED if below else NOT_SHOWN


def claim_verdict(verdicts: list[str]) -> str:
    if ABSENT in verdicts:
        return ABSENT
    return verdicts[0] if len(set(verdicts)) == 1 else MIXED


def _difference(better: ResultRecord | None, worse: ResultRecord | None, metric: str) -> PairedDifference | None:
    if better is None or worse is None or pairing_problem(better, worse, metric) is not None:
        return None
    return paired_difference(better, worse, metric)


def judge_claims(results: Mapping[str, ResultRecord]) -> list[ClaimResult]:
    """Every claim on one split's results (row key -> result)."""
    out = []
    for claim in CLAIMS:
        pairings = []
        for pairing in claim.pairings:
            better, worse = results.get(pairing.better), results.get(pairing.worse)
            diffs = {m: _difference(better, worse, m) for m in SHOWN_METRICS}
            pairings.append(PairingResult(pairing=pairing, diffs=diffs, verdict=pairing_verdict(diffs)))
        out.append(ClaimResult(claim=claim, pairings=tuple(pairings),
                               verdict=claim_verdict([p.verdict for p in pairings])))
    return out


def summary(claims: list[ClaimResult]) -> str:
    """``k of 5 reproduced`` and the names, e.g. for a board's README."""
    done = [c.claim.name for c in claims if c.verdict == REPRODUCED]
    return f"{len(done)} of {len(claims)} reproduced" + (f" ({'; '.join(done)})" if done else "")


def _cell(diff: PairedDifference | None, metric: str) -> str:
    if diff is None:
        return UNDEFINED
    scale, fmt = metric_info(metric).scale, digits(metric)
    return f"{scale * diff.diff:+{fmt}} [{scale * diff.ci_low:+{fmt}}, {scale * diff.ci_high:+{fmt}}]"


HEADERS: tuple[str, ...] = ("Claim", "Pairing (better − worse)", "Split",
                            *(f"Δ{metric_info(m).title}" for m in SHOWN_METRICS), "Pairing", "Claim verdict")


def rows(by_split: Mapping[str, list[ClaimResult]], titles: Mapping[str, str]) -> list[tuple[str, ...]]:
    """Table rows: per split, per claim, per pairing (the claim's verdict on its first line)."""
    out = []
    for split, claims in by_split.items():
        for result in claims:
            for i, p in enumerate(result.pairings):
                out.append((result.claim.name if i == 0 else "", p.pairing.text, titles[split],
                            *(_cell(p.diffs[m], m) for m in SHOWN_METRICS), p.verdict,
                            result.verdict if i == 0 else ""))
    return out


CAPTION = "The paper's claims: paired differences on the same windows"
NOTE = ("Δ = better − worse in the paper's direction, with its paired 95 % bootstrap interval (the replicates the "
        "two results store; unseen motions & scenes of a v2 split resample scenes). A pairing reproduces a claim "
        "when the interval of ΔCol or Δcol AUROC lies above 0 and neither lies below; reversed: the mirror; mixed: "
        "one each way; not shown: both hold 0. F1@4 is shown, not judged (benchmark.results.claims).")


def markdown(table: list[tuple[str, ...]], headline: Mapping[str, str]) -> str:
    lines = [f"## {CAPTION}", "", NOTE, "", *(f"- {split}: {text}" for split, text in headline.items()), "",
             "| " + " | ".join(HEADERS) + " |", "|" + "---|" * len(HEADERS)]
    lines += ["| " + " | ".join(row) + " |" for row in table]
    return "\n".join(lines) + "\n"


def latex(table: list[tuple[str, ...]]) -> str:
    lines = [f"% {CAPTION} (generated by benchmark.results.claims; do not edit)",
             "\\begin{tabular}{lll" + "c" * len(SHOWN_METRICS) + "ll}", "\\toprule",
             " & ".join(tex_escape(h) for h in HEADERS) + " \\\\", "\\midrule"]
    lines += [" & ".join(tex_escape(c) for c in row) + " \\\\" for row in table]
    return "\n".join([*lines, "\\bottomrule", "\\end{tabular}"]) + "\n"


def csv_text(by_split: Mapping[str, list[ClaimResult]]) -> str:
    """Long format in display units: one line per (split, claim, pairing, metric)."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(["split", "claim", "better", "worse", "metric", "diff", "ci_low", "ci_high", "p_value",
                     "pairing_verdict", "claim_verdict"])
    for split, claims in by_split.items():
        for result in claims:
            for p in result.pairings:
                for m in SHOWN_METRICS:
                    d, scale = p.diffs[m], metric_info(m).scale
                    nums = ["", "", "", ""] if d is None else [f"{scale * d.diff:.6g}", f"{scale * d.ci_low:.6g}",
                                                               f"{scale * d.ci_high:.6g}", f"{d.p_value:.6g}"]
                    writer.writerow([split, result.claim.name, p.pairing.better, p.pairing.worse, m, *nums,
                                     p.verdict, result.verdict])
    return buffer.getvalue()

