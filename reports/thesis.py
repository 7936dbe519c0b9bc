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
