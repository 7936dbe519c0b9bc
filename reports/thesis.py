"""The thesis's results (tables 4.1-4.3, medians over 31 runs unless noted)."""

# scenario: (total, baseline total, tuR s, baseline tuR s, mean rate after detection q/s,
#            baseline rate q/s)
RESULTS = {
    "one": (1900.0, 8300.0, 378.95, 35.74, 1.467, 4.575),
    "two": (2100.0, 6800.0, 443.12, 40.53, 1.157, 3.098),
    # scenario three's baseline is scenario two's (the thesis prints 8300 for its total)
    "three": (825.0, 8300.0, 152.37, 40.53, 0.541, 3.080),
}
DURATION_S = {"one": 1800.0, "two": 2400.0, "three": 3000.0}
# the thesis's baseline for scenario three is scenario two's, values after 2400 s dropped
BASELINE_OF = {"one": "one", "two": "two", "three": "two"}


def experiment_matrix() -> list[tuple[str, bool, float | None]]:
    """The runs of chapter 4, per condition in order: (scenario, baseline, duration_s
    override or None). A baseline that stands for other scenarios too runs as long as
    the longest of them (scenario two's, for scenario three's 3000 s; thesis 3.2)."""
    out = []
    for name, duration in DURATION_S.items():
        out.append((name, False, None))
        if BASELINE_OF[name] == name:
            longest = max(DURATION_S[s] for s, b in BASELINE_OF.items() if b == name)
            out.append((name, True, None if longest == duration else longest))
    return out
