"""Run figures side by side, as a text table (terminal) or a markdown table (report)."""

from __future__ import annotations

from fwid.offline.metrics import RunMetrics

COLUMNS = (
    ("verdict", "verdict", "{}"),
    ("max |LTR| true", "max_true_ltr", "{:.3f}"),
    ("max |LTR| pred", "max_predicted_ltr", "{:.3f}"),
    ("outcome", "outcome", "{}"),
    ("2-wheel lift s", "two_wheel_lift_time", "{:.2f}"),
    ("NHTSA tip-up", "tip_up", "{}"),
    ("peak lift mm", "max_lift_height_mm", "{:.0f}"),
    ("max |beta| deg", "max_sideslip_deg", "{:.1f}"),
    ("max rear slip deg", "max_rear_slip_deg", "{:.1f}"),
    ("yaw err RMS deg/s", "yaw_rate_rms_error_dps", "{:.1f}"),
    ("entry km/h", "entry_speed_kph", "{:.1f}"),
    ("speed loss km/h", "speed_loss_kph", "{:.1f}"),
    ("cones", "cones_struck", "{}"),
    ("max path dev m", "max_path_deviation", "{:.2f}"),
    ("peak torque N m", "peak_torque", "{:.0f}"),
    ("RMS torque N m", "rms_torque", "{:.0f}"),
)


def _mode_cell(metrics: RunMetrics) -> str:
    short = {"PASSIVE": "P", "NORMAL": "N", "LATERAL_STABILITY": "LS", "ROLLOVER_PREVENTION": "RP"}
    return " ".join(f"{short[m]}:{t:.1f}" for m, t in metrics.mode_time.items() if t > 0)


def rows(runs: dict[str, RunMetrics]) -> tuple[list[str], list[list[str]]]:
    header = ["run", *(title for title, _, _ in COLUMNS), "mode time s"]
    body = [[label, *(fmt.format(getattr(m, attr)) for _, attr, fmt in COLUMNS), _mode_cell(m)]
            for label, m in runs.items()]
    return header, body


def text_table(runs: dict[str, RunMetrics]) -> str:
    """Transposed (one column per run): the figures read down, runs compare across."""
    header, body = rows(runs)
    width = max(len(h) for h in header)
    cells = [max(len(row[i]) for row in body) for i in range(len(header))]
    col = max(max(cells), 10)
    lines = []
    for i, name in enumerate(header):
        lines.append(f"{name:<{width}}  " + "  ".join(f"{row[i]:>{col}}" for row in body))
    return "\n".join(lines)


def markdown_cell(text: str) -> str:
    return text.replace("|", "\\|")     # "max |LTR|" would split a markdown cell


def markdown_table(runs: dict[str, RunMetrics]) -> str:
    header, body = rows(runs)
    lines = ["| " + " | ".join(map(markdown_cell, header)) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(map(markdown_cell, row)) + " |" for row in body]
    return "\n".join(lines)
