"""Robustness: the plant deviates from the vehicle the controller assumes, and is not told.

Mismatches (issue 7): mass +15 %, CoG 0.1 m higher, road mu 20 % below the controller's
assumption (vehicle.road_friction = 1.0), sensor noise doubled, in-wheel-motor lag doubled; one
at a time and all together. Cases: the fishhook at 65 km/h both directions (the paper's case:
two-wheel lift must still be prevented for each single mismatch) and ISO 3888-2 at 45 km/h
(both pass on the nominal plant) and 55 km/h (both fail). The plant measures the fishhook's
handwheel amplitude on itself (as NHTSA does on the vehicle under test): +3.3 % for mass +15 %,
+0.7 % for CoG +0.1 m and for mu -20 %, unchanged for noise and motor lag.
"""

from __future__ import annotations

from fwid.offline.runner import Case
from fwid.plant_emulator.settings import Mismatch

SINGLE: tuple[tuple[str, Mismatch], ...] = (
    ("mass +15%", Mismatch(mass_scale=1.15)),
    ("CoG +0.1 m", Mismatch(cg_height_offset=0.1)),
    ("mu -20%", Mismatch(friction_scale=0.8)),
    ("sensor noise x2", Mismatch(sensor_noise_scale=2.0)),
    ("motor lag x2", Mismatch(motor_lag_scale=2.0)),
)
ALL = ("all together", Mismatch(mass_scale=1.15, cg_height_offset=0.1, friction_scale=0.8,
                                sensor_noise_scale=2.0, motor_lag_scale=2.0))
MISMATCHES = (("nominal", Mismatch()), *SINGLE, ALL)


def robustness_cases(fishhook_kph: float = 65.0, iso_speeds: tuple[float, ...] = (45.0, 55.0),
                     directions: tuple[str, ...] = ("left", "right")) -> list[Case]:
    cases = [Case("fishhook", fishhook_kph, d, m, tag=tag)
             for d in directions for tag, m in MISMATCHES]
    cases += [Case("iso3888_2", v, "left", m, tag=tag)
              for v in iso_speeds for tag, m in MISMATCHES]
    return cases


def robustness_table(results: list) -> str:
    """Markdown: one row per case and mismatch, passive beside controlled."""
    header = ["manoeuvre", "mismatch", "passive", "controlled", "max abs LTR p / c",
              "2-wheel lift s p / c", "max abs beta deg p / c", "cones p / c",
              "c: time in RP s", "RTF c"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for r in results:
        p, a = r.metrics["passive"], r.metrics["active"]
        c = r.case
        lines.append("| " + " | ".join([
            f"{c.manoeuvre} {c.entry_speed_kph:g} km/h {c.direction}", c.tag or "nominal",
            p.verdict.upper(), a.verdict.upper(),
            f"{p.max_true_ltr:.3f} / {a.max_true_ltr:.3f}",
            f"{p.two_wheel_lift_time:.2f} / {a.two_wheel_lift_time:.2f}",
            f"{p.max_sideslip_deg:.1f} / {a.max_sideslip_deg:.1f}",
            f"{p.cones_struck} / {a.cones_struck}",
            f"{a.mode_time.get('ROLLOVER_PREVENTION', 0.0):.2f}",
            f"{r.real_time_factor['active']:.1f}"]) + " |")
    return "\n".join(lines)
