#!/usr/bin/env python3
"""Writes diagnose/tests/fixtures/text_metrics.json: ROUGE-L (rouge-score) and corpus
BLEU-4 (sacrebleu, default 13a tokenizer) on a fixed sample, so that the Rust
metrics are checked against the reference implementations without Python at test
time. Run once in a scratch venv:

    python3 -m venv /tmp/venv && /tmp/venv/bin/pip install rouge-score sacrebleu
    /tmp/venv/bin/python tools/diagnose/text_metrics_fixture.py
"""
import json
from importlib.metadata import version
from pathlib import Path

import sacrebleu
from rouge_score import rouge_scorer
from sacrebleu.tokenizers.tokenizer_13a import Tokenizer13a

OUT = Path(__file__).resolve().parents[2] / "diagnose/tests/fixtures/text_metrics.json"

PAIRS = [
    ("A crack 0.45 mm wide and 1200 mm long runs across the deck soffit.",
     "Inspection of the deck found a crack 0.45 mm wide at its widest and 1200 mm long."),
    ("Under AASHTO MBEI Defect 1130 the width puts it in condition state CS2.",
     "That places it in condition state 2 (fair) under AASHTO MBEI defect 1130."),
    ("Seal the crack and re-measure it at the next inspection; rectify within 28 days.",
     "We recommend sealing or injecting the crack and re-measuring it at the next inspection."),
    ("The spall is 40 mm deep and 300 mm across, so CS3 (poor).",
     "Concrete has broken away from the pier over 300 mm, to a depth of 40 mm."),
    ("Exposed bars, no section loss: CS2 under AASHTO MBEI defect 1090.",
     "Under AASHTO MBEI defect 1090 this is condition state 2."),
    ("Risk: high. Area 0.12 m² at pier 3-4, ring 210.",
     "The area is 0.12 m² between piers 3 and 4."),
    ("It exceeds the 0.3 mm limit of EN 1992-1-1 Table 7.1N (XD3) & the ACI 224R-01 guide.",
     "It also exceeds the 0.3 mm limit that EN 1992-1-1 Table 7.1N sets for exposure class XD3."),
    ("No deadline.", "There is no contractual deadline for it."),
    ("Steel girder G2: freckled rust over 500 mm, \"no loss\", recoat.",
     "Rust covers roughly 500 mm of the steelwork at girder G2. Spot-clean and repaint the rusted area."),
    ("Crack, 1,250 mm long; width 0.18 mm. CS2.", "A 1,250 mm long crack with a peak width of 0.18 mm; condition state 2."),
    ("The delamination sounds hollow &amp; spans 100 mm.", "Sounding found a hollow area about 100 mm across."),
    ("x", "a completely different reference sentence"),
]

TOKENIZE = [
    "Width 0.45 mm, CS2 (fair); 1,200 mm long.",
    "pier 3-4, a.b,c -5 x-ray 7.1N/XD3 [note] {a} ~b `c` 'q' \"d\" 50% $2 #3 @4 ^5 _6 |7",
    "end. 3.5. 2,x ,9 .5 a&amp;b &lt;c&gt; m²",
]


def main():
    scorer = rouge_scorer.RougeScorer(["rougeL"])
    pairs = []
    for hyp, ref in PAIRS:
        s = scorer.score(ref, hyp)["rougeL"]
        pairs.append({"hypothesis": hyp, "reference": ref, "rouge_l": {"precision": s.precision, "recall": s.recall, "fmeasure": s.fmeasure}})
    hyps, refs = [p[0] for p in PAIRS], [p[1] for p in PAIRS]
    bleu = sacrebleu.corpus_bleu(hyps, [refs])
    sub = sacrebleu.corpus_bleu(hyps[:3], [refs[:3]])
    tok = Tokenizer13a()
    fixture = {
        "produced_by": "tools/diagnose/text_metrics_fixture.py",
        "versions": {"rouge-score": version("rouge-score"), "sacrebleu": version("sacrebleu")},
        "pairs": pairs,
        "corpus_bleu": {"score": bleu.score, "precisions": bleu.precisions, "bp": bleu.bp, "sys_len": bleu.sys_len, "ref_len": bleu.ref_len},
        "corpus_bleu_first_3": {"score": sub.score, "precisions": sub.precisions, "bp": sub.bp, "sys_len": sub.sys_len, "ref_len": sub.ref_len},
        "tokenize_13a": [{"text": t, "tokens": tok(t).split()} for t in TOKENIZE],
    }
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(fixture, indent=1, ensure_ascii=False) + "\n")
    print(f"corpus BLEU {bleu.score:.4f}; wrote {OUT}")


if __name__ == "__main__":
    main()
