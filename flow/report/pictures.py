"""The report's pictures: the final placement of each method's best seed per design, one seed's stages per
method with each stage's HPWL and time, and the MacroDiff+ denoising GIFs."""

from __future__ import annotations

from flow.report.designs import FoundDesign, stage_hpwl
from flow.report.images import Images
from flow.report.seeds import SeedView, StageView
from flow.stages.folders import STAGE_OUTPUTS

# the stages that write a placement (flow.stages.folders): sample, legalize, place, finalize
PICTURE_STAGES = tuple(st for st, out in STAGE_OUTPUTS.items() if out.endswith(".pl"))


def best_seed(seeds: list[SeedView]) -> SeedView | None:
    """The successful seed of lowest HPWL (the lower seed on a tie)."""
    ok = [s for s in seeds if s.hpwl is not None]
    return min(ok, key=lambda s: (s.hpwl, s.seed)) if ok else None


def _picture(seed: SeedView, st: StageView | None, found: FoundDesign, images: Images) -> tuple[str | None, bool]:
    """(src, drawn here): the run's own PNG, else one drawn from the stage's placement file."""
    name = f"{seed.design}-{seed.folder.parent.name}-seed{seed.seed}-{st.tag if st else 'none'}"
    if st is not None and st.png is not None:
        return images.file(st.png, name), False
    if st is None:
        return None, False
    title = f"{seed.design} {seed.method} seed{seed.seed}: {st.name}"
    return images.draw(found, st.pl, title, name), True


def final_cards(seeds_by_method: dict[str, list[SeedView]], found: FoundDesign, images: Images) -> list[dict]:
    """One card per method: its best seed's final placement (or why there is none)."""
    cards = []
    for method, seeds in seeds_by_method.items():
        best = best_seed(seeds)
        if best is None:
            cards.append({"method": method, "seed": None, "img": None, "drawn": False, "hpwl": None, "legal": None,
                          "congestion_img": None, "ace_10": None, "why": f"no successful seed (of {len(seeds)})"})
            continue
        final = best.stage("finalize") or next((s for s in reversed(best.stages) if s.pl), None)
        src, drawn = _picture(best, final, found, images)
        cong = images.draw_congestion(found, final.pl if final else None,
                                      f"{best.design} {method} seed{best.seed}: congestion",
                                      f"{best.design}-{best.folder.parent.name}-seed{best.seed}-congestion")
        ace = (best.metrics.get("congestion") or {}).get("ace_10")
        cards.append({"method": method, "seed": best.seed, "img": src, "drawn": drawn, "hpwl": best.hpwl,
                      "congestion_img": cong, "ace_10": ace,
                      "legal": best.metrics.get("legal"), "of": sum(s.hpwl is not None for s in seeds),
                      "why": None if src else f"no picture: {found.note}"})
    return cards


def _stage_note(seed: SeedView, st: StageView) -> str:
    info = st.info
    if st.name == "legalize" and "moved" in info:
        return f"{info['moved']} macros moved, total displacement {info.get('displacement_total', 0):.4g}"
    if st.name == "place" and info.get("placer"):
        its = f", {info['iterations']} iterations" if info.get("iterations") is not None else ""
        return f"placer {info['placer']}{its}"
    if st.name == "finalize":
        if info.get("repaired"):
            return "repaired in finalize (cell legalizer + detailed placement)"
        return "legal" if info.get("legal") else "ILLEGAL"
    return ""


def _stage_hpwl(seed: SeedView, st: StageView, found: FoundDesign) -> tuple[float | None, str]:
    """A stage's HPWL and where it comes from."""
    if st.name == "finalize" and seed.hpwl is not None:
        return seed.hpwl, "metrics.json"
    exact = stage_hpwl(found, st.pl)
    if exact is not None:
        return exact, "exact, from the stage's .pl"
    if st.name == "place" and st.info.get("placer_hpwl") is not None:
        return float(st.info["placer_hpwl"]), "the placer's report"
    return None, found.note


def stage_block(method: str, candidates: list[SeedView], found: dict[str, FoundDesign], images: Images) -> dict:
    """One seed of a method (its best seed on the first design where it has one) through its stages."""
    seed = next((b for d in dict.fromkeys(s.design for s in candidates)
                 if (b := best_seed([s for s in candidates if s.design == d]))), None)
    seed = seed or next((s for s in candidates if s.stages), None)
    if seed is None:
        return {"method": method, "seed": None, "stages": []}
    cards = []
    for name in PICTURE_STAGES:
        st = seed.stage(name)
        if st is None:
            continue
        src, drawn = _picture(seed, st, found[seed.design], images)
        hpwl, where = _stage_hpwl(seed, st, found[seed.design])
        seconds = st.seconds if st.seconds is not None else (seed.metrics.get("stage_seconds") or {}).get(name)
        cards.append({"name": name, "tag": st.tag, "img": src, "drawn": drawn, "hpwl": hpwl, "hpwl_from": where,
                      "seconds": seconds, "note": _stage_note(seed, st)})
    return {"method": method, "seed": seed.seed, "design": seed.design, "status": seed.status, "stages": cards,
            "total_seconds": seed.metrics.get("total_seconds"), "folder": str(seed.folder)}


def gif_cards(groups: dict[tuple[str, str], list[SeedView]], images: Images) -> list[dict]:
    """One recorded denoising GIF per (design, method): the best seed's, else the first seed's that has one."""
    out = []
    for (design, method), seeds in groups.items():
        best = best_seed(seeds)
        order = ([best] if best else []) + [s for s in seeds if s is not best]
        seed = next((s for s in order if s.gif()), None)
        if seed is not None:
            out.append({"design": design, "method": method, "seed": seed.seed,
                        "img": images.file(seed.gif(), f"{design}-{method}-seed{seed.seed}-denoising")})
    return out
