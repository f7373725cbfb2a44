"""Model selection on the paper's cases (issue 6, part 3): for each case and cell group the
chosen model, its stated error estimate, the measured difference from the full inertial
model (before the first contact, and over the whole run), and the speed-up.

Writes ``docs/charts/model_selection.{json,csv,md}`` and a chart of measured difference
against estimate (``model_selection.png``: every point must lie below the diagonal).

Usage: ``python -m benchmarks.charts.model_selection [--quick] [--plot-only]``
"""

from __future__ import annotations

from benchmarks.charts.chartio import chart_main, load_rows, stamp

CASES = ("sieve_trap", "posts_circular", "posts_oval_tilted", "posts_oval_rotated")
NAME = "model_selection"


def measure(quick):
    from cases import load_case
    from cases.model_check import check, within
    from tracker import CellShape
    from tracker.selection import select_model

    rows = []
    for name in CASES:
        case = load_case(name)
        t_end = 0.05 if quick else None
        for r in check(case, count=2 if quick else 3, t_end=t_end):
            r["within"] = within(r)
            rows.append(r)
            print(
                f"{name:>18} {r['group']:>9}: {r['selected']:>10}, est {r['estimate_um']:.3g} um "
                f"{r['estimate_deg']:.3g} deg; before contact {r['diff_um_before_contact']:.3g} um "
                f"{r['diff_deg_before_contact']:.3g} deg; whole run {r['diff_um']:.3g} um; "
                f"speed-up {r['speedup']:.1f}x; within {r['within']}",
                flush=True,
            )
    # a scene where inertia matters: a 10 um glass bead at 1 m/s past 10 um features
    bead = CellShape(a=5e-6, beta=1.0, density=2500.0)
    c = select_model(bead, speed=1.0, length=10e-6, height=50e-6, path_length=1e-3)
    meta = {"inertial_scene": {"stokes": c.numbers["stokes"], "selected": c.model, "text": str(c)}}
    return rows, meta


def write_markdown(doc, path):
    lines = [
        "| case | cells | chosen | St | estimate (um / deg) | measured before contact "
        "(um / deg) | whole run (um / deg) | same outcome | speed-up |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in doc["rows"]:
        lines.append(
            f"| {r['case']} | {r['group']} | {r['selected']}, gravity "
            f"{'on' if r['gravity'] else 'off'} | {r['stokes']:.1e} | "
            f"{r['estimate_um']:.3f} / {r['estimate_deg']:.2f} | "
            f"{r['diff_um_before_contact']:.3f} / {r['diff_deg_before_contact']:.2f} | "
            f"{r['diff_um']:.2f} / {r['diff_deg']:.1f} | {'yes' if r['same_status'] else 'no'} "
            f"| {r['speedup']:.1f}x |"
        )
    s = doc["meta"]["inertial_scene"]
    lines.append("")
    lines.append(
        f"A 10 um glass bead at 1 m/s past 10 um features: St = {s['stokes']:.2g}, "
        f"chosen model: {s['selected']}."
    )
    path.write_text("\n".join(lines) + "\n")


def plot(jpath, png):
    import matplotlib.pyplot as plt

    doc = load_rows(jpath)
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.2))
    for ax, (est, meas, unit) in zip(
        axes,
        (
            ("estimate_um", "diff_um_before_contact", "um"),
            ("estimate_deg", "diff_deg_before_contact", "deg"),
        ),
        strict=True,
    ):
        for k, case in enumerate(CASES):
            pts = [r for r in doc["rows"] if r["case"] == case]
            ax.loglog(
                [r[est] for r in pts], [max(r[meas], 1e-6) for r in pts], "os^v"[k], label=case
            )
        lim = [1e-3, 30] if unit == "um" else [1e-2, 100]
        ax.loglog(lim, lim, "k--", lw=0.8, label="measured = estimate")
        ax.set_xlabel(f"stated estimate ({unit})")
        ax.set_ylabel(f"measured full - chosen, before contact ({unit})")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    stamp(axes[0], doc["machine"])
    fig.suptitle("Chosen (overdamped) against full (inertial) model", fontsize=11)
    fig.tight_layout()
    fig.savefig(png, dpi=110)
    plt.close(fig)
    return png


def main(argv=None):
    def after(jpath, png):
        write_markdown(load_rows(jpath), png.with_suffix(".md"))

    chart_main(__doc__, NAME, measure, plot, argv, after=after)


if __name__ == "__main__":
    main()
