"""One colour, line style and legend label per interaction model, the same in every figure
(runs, sweeps, reports, animations)."""

from __future__ import annotations

MODEL_STYLE = {"active": ("#ff910a", "-", "active (Algorithm 1)"),
               "passive": ("#828282", "--", "passive"),
               "complete": ("#1f77b4", ":", "complete information"),
               "active_oracle": ("#2ca02c", "-.", "active, learners' true model known"),
               "active_inferred": ("#9467bd", (0, (6, 2, 1, 2)), "active, learners' model inferred")}
_OTHER = ("#8c564b", "#e377c2", "#17becf", "#bcbd22")
TIME = "time [s]"


def model_style(model: str) -> tuple[str, str, str]:
    """(colour, line style, legend label) of an interaction model, the same in every figure."""
    if model in MODEL_STYLE:
        return MODEL_STYLE[model]
    return _OTHER[sum(map(ord, model)) % len(_OTHER)], "-.", model


def line_kw(model: str) -> dict:
    color, ls, label = model_style(model)
    return {"color": color, "ls": ls, "label": label}


#: hatches of the second, third, … band drawn on one panel (the first is filled)
HATCHES = ("///", "\\\\\\", "xx", "..")


def band_kw(model: str, k: int) -> dict:
    """fill_between keywords of the k-th ±1σ band on a panel (k = 0, 1, …) in ``model``'s colour:
    the first filled, the next ones hatched with an outline in the model's line style, so that
    overlapping bands stay apart."""
    color, ls, label = model_style(model)
    if k == 0:
        return {"color": color, "alpha": 0.2, "lw": 0, "label": f"{label} ±1σ"}
    return {"facecolor": "none", "edgecolor": color, "hatch": HATCHES[(k - 1) % len(HATCHES)],
            "lw": 0.8, "ls": ls, "label": f"{label} ±1σ"}
