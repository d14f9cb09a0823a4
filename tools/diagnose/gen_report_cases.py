#!/usr/bin/env python3
"""Writes diagnose/data/report_cases/cases.jsonl: defect cases for `twinvault bench
diagnose` with a reference report each.

The reference condition state, citations and deadline are computed here from
../shared/data/codes/FACTS.md by this script's own rules (not by the Rust code
under test), and the reference text comes from sentence templates written by hand
per case family, in an inspector's wording that the grounded generator does not
share. Deterministic: rerunning rewrites the same file.

    python3 tools/diagnose/gen_report_cases.py
"""
import json
import random
from pathlib import Path

OUT = Path(__file__).resolve().parents[2] / "diagnose/data/report_cases/cases.jsonl"
rng = random.Random(20270115)

COMPONENTS = {
    "deck": ["deck soffit, span {s}, {side} edge", "deck slab of span {s}, near the {side} parapet", "top surface of the deck, span {s}, {side} lane"],
    "girder": ["girder G{g}, span {s}, {d} m from pier {p}", "bottom flange of girder G{g} at midspan of span {s}", "web of girder G{g}, span {s}, near the {side} bearing"],
    "pier": ["pier {p}, {side} face of the column", "cap beam of pier {p}, under bearing B{g}", "pier {p} shaft, {d} m above ground"],
    "abutment": ["{side} abutment, breast wall", "wing wall of the {side} abutment", "{side} abutment bearing shelf"],
    "tunnel_lining": ["tunnel lining ring {r}, crown", "tunnel lining ring {r}, {side} sidewall", "segment joint at ring {r}, {side} haunch"],
    "culvert_barrel": ["culvert barrel, {d} m from the inlet, soffit", "culvert barrel wall, {side} side, {d} m from the outlet", "culvert invert {d} m from the inlet"],
    "bearing": ["bearing B{g} on pier {p}", "bearing stiffener of girder G{g} at pier {p}"],
}
WORDS = {"deck": "deck", "girder": "girder", "pier": "pier", "abutment": "abutment", "tunnel_lining": "tunnel lining", "culvert_barrel": "culvert barrel", "bearing": "bearing"}
EN_LIMIT = {"X0": 0.4, "XC1": 0.4, "XC2": 0.3, "XC3": 0.3, "XC4": 0.3, "XD1": 0.3, "XD2": 0.3, "XD3": 0.3, "XS1": 0.3, "XS2": 0.3, "XS3": 0.3}
ACI_LIMIT = {"dry_air": 0.41, "humid": 0.30, "de_icing": 0.18, "seawater": 0.15, "water_retaining": 0.10}
ACI_WORDS = {"dry_air": "dry air", "humid": "humid air", "de_icing": "de-icing chemicals", "seawater": "seawater spray", "water_retaining": "a water-retaining structure"}
GB_LIMIT = {"gb_mild": 0.3, "gb_aggressive": 0.2}
DEADLINE = {1: None, 2: 28, 3: 14}


def location(component):
    t = rng.choice(COMPONENTS[component])
    return t.format(s=rng.randint(1, 4), side=rng.choice(["north", "south", "east", "west"]), g=rng.randint(1, 6),
                    d=rng.choice([1.5, 2.0, 3.4, 4.8, 6.2, 7.5]), p=rng.randint(1, 3), r=rng.randint(10, 480))


def context_code(material):
    """An exposure under one code family; prestressed cases use EN 1992-1-1 only."""
    family = "en" if material == "prestressed_concrete" else rng.choice(["en", "en", "aci", "gb"])
    if family == "en":
        return {"exposure": rng.choice(list(EN_LIMIT))}
    if family == "aci":
        return {"environment": rng.choice(list(ACI_LIMIT))}
    return {"environment": rng.choice(list(GB_LIMIT))}


def limit_citation(case):
    """The durability limit the crack breaches, as (id, limit, wording), or None."""
    w, mat = case["defect"]["width_mm"], case["defect"]["material"]
    exp, env = case.get("exposure"), case.get("environment")
    if mat == "prestressed_concrete":
        return ("en-1992-1-1-7.1n-psc", 0.2, "the 0.2 mm EN 1992-1-1 limit for bonded prestressed members") if exp and w > 0.2 else None
    if exp:
        lim = EN_LIMIT[exp]
        return (f"en-1992-1-1-7.1n-{exp.lower()}", lim, f"the {lim} mm limit that EN 1992-1-1 Table 7.1N sets for exposure class {exp}") if w > lim else None
    if env in ACI_LIMIT:
        lim = ACI_LIMIT[env]
        return (f"aci-224r-01-4.1-{env.replace('_', '-')}", lim, f"the ACI 224R-01 guide value of {lim:.2f} mm for {ACI_WORDS[env]}") if w > lim else None
    lim = GB_LIMIT[env]
    return (f"gb-50010-limit-{lim}", lim, f"the {lim} mm permitted width of GB 50010 for this environment class") if w > lim else None


def fmt(v):
    return f"{v:.2f}".rstrip("0").rstrip(".") if v < 10 else f"{v:.0f}"


CRACK_OPEN = [
    "Inspection of the {comp} found a crack at the {loc}, {w} mm wide at its widest and {l} mm long.",
    "A crack runs for {l} mm across the {loc}; its maximum width is {w} mm.",
    "At the {loc} the {comp} shows a crack of {w} mm maximum width over a length of {l} mm.",
    "We recorded a {l} mm long crack on the {comp} ({loc}) with a peak width of {w} mm.",
]
CRACK_SPACING = [" Neighbouring cracks repeat at about {sp} mm centres.", " The cracks are spaced roughly {sp} mm apart."]
CRACK_STATE = {
    1: ["This is below the first threshold of {clause}, so the cracking stays in condition state 1.", "Under {clause} the crack is still good, condition state 1."],
    2: ["That places it in condition state 2 (fair) under {clause}.", "Against {clause} the crack rates as fair, condition state 2.", "According to {clause} this is condition state 2."],
    3: ["This exceeds the fair band of {clause} and the cracking is poor, condition state 3.", "Under {clause} the cracking is rated condition state 3 (poor).", "By {clause} this is condition state 3."],
}
WHY_SPACING = " The close spacing, not the width, governs the rating."
LIMIT = ["The width is also above {lim}.", "It also exceeds {lim}, so durability is at risk.", "In addition it is wider than {lim}."]
NO_LIMIT = ["The width stays within the applicable durability limit.", "No durability crack-width limit is breached.", ""]
ACTION = {
    ("crack", 1): ["No repair is needed; keep it under routine inspection.", "Record it and check it again at the next routine visit."],
    ("crack", 2): ["We recommend sealing or injecting the crack and re-measuring it at the next inspection.", "The crack should be sealed and its width checked again next time."],
    ("crack", 3): ["The crack needs injection and an investigation of its cause, followed by a re-inspection of the element.", "Inject the crack, find out why it opened and inspect the element again."],
    ("spalling", 2): ["Loose concrete should be removed and the spall patched with repair mortar.", "Make the area safe by taking down loose material, then patch it."],
    ("spalling", 3): ["Break out to sound concrete, treat the bars and rebuild the cover.", "The repair is to cut back to sound concrete, protect the reinforcement and reinstate the cover."],
    ("exposed_rebar", 2): ["Clean and coat the bars, then reinstate the cover.", "The exposed steel should be cleaned, protected and covered again."],
    ("exposed_rebar", 3): ["Assess the remaining bar section, add or replace bars as needed and rebuild the cover.", "An engineer should check the lost section; supplement the bars and restore the cover."],
    ("corrosion", 2): ["Clean the affected steel and recoat it.", "Spot-clean and repaint the rusted area."],
    ("corrosion", 3): ["Measure the remaining thickness, strengthen or replace the affected parts and recoat.", "Gauge the steel that is left, repair or replace the weakened parts and repaint."],
}
DEADLINE_TEXT = {
    None: ["No rectification deadline applies.", "There is no contractual deadline for it."],
    28: ["Under the concession it must be rectified within 28 days.", "The contract allows 28 days for the repair."],
    14: ["The concession requires rectification within 14 days.", "This must be repaired within 14 days under the contract."],
}


def crack_case(material, i):
    comp = rng.choice(["deck", "girder", "pier", "abutment", "tunnel_lining", "culvert_barrel"])
    if material == "prestressed_concrete":
        w = rng.choice([0.04, 0.07, 0.09, 0.10, 0.12, 0.15, 0.18, 0.21, 0.23, 0.24, 0.3, 0.42, 0.6])
    else:
        w = rng.choice([0.08, 0.12, 0.18, 0.22, 0.26, 0.29, 0.30, 0.32, 0.35, 0.38, 0.45, 0.6, 0.85, 1.1, 1.27, 1.4, 1.9, 2.6])
    defect = {"class": "crack", "material": material, "width_mm": w, "length_mm": rng.choice([350, 600, 850, 1200, 1650, 2300, 3100])}
    if material == "reinforced_concrete" and rng.random() < 0.25:
        defect["spacing_mm"] = rng.choice([220, 280, 450, 700, 900, 1200])
    case = {"defect": defect, "component": comp, "location": location(comp), **context_code(material)}
    if material == "prestressed_concrete":
        cs, clause, ident = (1 if w < 0.10 else 2 if w <= 0.23 else 3), "AASHTO MBEI defect 1110", "aashto-mbei-1110"
        by_spacing = False
    else:
        cw = 1 if w < 0.30 else 2 if w <= 1.27 else 3
        sp = defect.get("spacing_mm")
        cspace = 1 if sp is None or sp > 914.4 else 2 if sp >= 304.8 else 3
        cs, clause, ident, by_spacing = max(cw, cspace), "AASHTO MBEI defect 1130", "aashto-mbei-1130", cspace > cw
    lim = limit_citation(case)
    cites = [ident] + ([lim[0]] if lim else [])
    parts = [rng.choice(CRACK_OPEN).format(comp=WORDS[comp], loc=case["location"], w=fmt(w), l=defect["length_mm"])]
    if "spacing_mm" in defect:
        parts[0] += rng.choice(CRACK_SPACING).format(sp=defect["spacing_mm"])
    parts.append(rng.choice(CRACK_STATE[cs]).format(clause=clause) + (WHY_SPACING if by_spacing else ""))
    parts.append(rng.choice(LIMIT).format(lim=lim[2]) if lim else rng.choice(NO_LIMIT))
    parts += [rng.choice(ACTION[("crack", cs)]), rng.choice(DEADLINE_TEXT[DEADLINE[cs]])]
    return case, cs, cites, parts


SPALL_OPEN = [
    "A spall was found at the {loc}: {dp} mm deep and {ex} mm across.",
    "The {comp} has spalled at the {loc}, leaving a recess {ex} mm wide and {dp} mm deep.",
    "Concrete has broken away from the {loc} over {ex} mm, to a depth of {dp} mm.",
]
SPALL_STATE = {2: ["Both the depth and the extent are within the fair limits of AASHTO MBEI defect 1080, condition state 2.", "Under AASHTO MBEI defect 1080 it is a fair spall, condition state 2."],
               3: ["Because it is {why}, AASHTO MBEI defect 1080 rates it condition state 3.", "AASHTO MBEI defect 1080 puts a spall {why} in condition state 3 (poor)."]}


def spall_case(material, i):
    comp = rng.choice(["deck", "girder", "pier", "abutment", "tunnel_lining", "culvert_barrel"])
    dp, ex = rng.choice([6, 10, 15, 20, 25, 28, 35, 48, 60]), rng.choice([60, 90, 120, 150, 180, 240, 320, 450])
    defect = {"class": "spalling", "material": material, "depth_mm": dp, "extent_mm": ex}
    case = {"defect": defect, "component": comp, "location": location(comp), **context_code(material)}
    why = " and ".join(w for w, c in [("deeper than 25 mm", dp > 25), ("wider than 150 mm", ex > 150)] if c)
    cs = 3 if why else 2
    parts = [rng.choice(SPALL_OPEN).format(loc=case["location"], comp=WORDS[comp], dp=dp, ex=ex),
             rng.choice(SPALL_STATE[cs]).format(why=why), rng.choice(ACTION[("spalling", cs)]), rng.choice(DEADLINE_TEXT[DEADLINE[cs]])]
    return case, cs, ["aashto-mbei-1080"], parts


BAR_OPEN = [
    "Reinforcing bars are exposed over {ex} mm at the {loc}.",
    "At the {loc} the cover has gone and {ex} mm of reinforcement can be seen.",
]
STEEL_OPEN = [
    "The steel at the {loc} is corroded over about {ex} mm.",
    "Rust covers roughly {ex} mm of the steelwork at the {loc}.",
]
LOSS = {False: ["The bars show no measurable loss of section.", "There is surface rust but no loss of section."],
        True: ["Callipers show a measurable loss of section.", "Part of the section has been lost to corrosion."]}
BAR_STATE = {2: "Under AASHTO MBEI defect 1090 this is condition state 2.", 3: "AASHTO MBEI defect 1090 rates exposed bars with section loss condition state 3."}
STEEL_STATE = {2: "Freckled rust of this kind is condition state 2 under AASHTO MBEI defect 1000.", 3: "With section loss, AASHTO MBEI defect 1000 gives condition state 3."}


def steel_case(cls, material, i):
    comp = rng.choice(["girder", "bearing", "culvert_barrel"] if cls == "corrosion" else ["deck", "girder", "pier", "abutment", "tunnel_lining"])
    loss, ex = rng.random() < 0.45, rng.choice([80, 150, 220, 400, 650, 900])
    defect = {"class": cls, "material": material, "extent_mm": ex, "section_loss": loss}
    case = {"defect": defect, "component": comp, "location": location(comp)}
    if cls == "exposed_rebar":
        case.update(context_code(material))
    cs = 3 if loss else 2
    opener, states, ident = (BAR_OPEN, BAR_STATE, "aashto-mbei-1090") if cls == "exposed_rebar" else (STEEL_OPEN, STEEL_STATE, "aashto-mbei-1000")
    parts = [rng.choice(opener).format(loc=case["location"], ex=ex), rng.choice(LOSS[loss]), states[cs],
             rng.choice(ACTION[(cls, cs)]), rng.choice(DEADLINE_TEXT[DEADLINE[cs]])]
    return case, cs, [ident], parts


def main():
    plan = ([("crack-rc", lambda i: crack_case("reinforced_concrete", i))] * 42 + [("crack-psc", lambda i: crack_case("prestressed_concrete", i))] * 16
            + [("spall-rc", lambda i: spall_case("reinforced_concrete", i))] * 18 + [("spall-psc", lambda i: spall_case("prestressed_concrete", i))] * 6
            + [("bar-rc", lambda i: steel_case("exposed_rebar", "reinforced_concrete", i))] * 12 + [("bar-psc", lambda i: steel_case("exposed_rebar", "prestressed_concrete", i))] * 4
            + [("steel", lambda i: steel_case("corrosion", "steel", i))] * 14)
    OUT.parent.mkdir(parents=True, exist_ok=True)
    counts = {}
    with OUT.open("w") as f:
        for family, make in plan:
            counts[family] = counts.get(family, 0) + 1
            case, cs, cites, parts = make(counts[family])
            case = {"id": f"{family}-{counts[family]:03d}", **case}
            case["reference"] = {"condition_state": f"CS{cs}", "citations": cites, "deadline_days": DEADLINE[cs],
                                 "text": " ".join(p for p in parts if p)}
            f.write(json.dumps(case, ensure_ascii=False) + "\n")
    print(f"{sum(counts.values())} cases -> {OUT}")


if __name__ == "__main__":
    main()
