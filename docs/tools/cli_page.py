"""Writes docs/cli.md: the prose of each subcommand and its ``--help`` text, so the page
cannot drift from the program (tests/test_docs_pages.py checks it is current).

    python docs/tools/cli_page.py
"""

from __future__ import annotations

import contextlib
import io
import os
import re
import sys
from pathlib import Path

PAGE = Path(__file__).resolve().parents[1] / "cli.md"

PROSE = {
    "demo": """The main job on the embedded example: first a physics check (the published table 4-1/4-2
through its case file, both methods side by side), then the Monte Carlo study of the shipped
illustrative crash3 case (`illustrative_crash3`: made-up vehicles and uncertainties, not a real
collision), written as a report. Without `--out` the report goes to `crashmc-demo/`, or to the
first of `crashmc-demo-2/`, `crashmc-demo-3/`, … that holds no report yet. Same options as
`crashmc mc`.

```bash
crashmc demo
crashmc demo --samples 1e5 --seed 2 --units metric
```""",
    "solve": """Solves a case with both methods where its inputs allow and prints them side by side. A
case with both pre-impact speeds and `theta_n` runs the momentum method (§3); one with
`theta_e` and an energy, or crush profiles and stiffness for both vehicles (or a barrier), runs
the energy method (§4, crash3 from the profiles, §6). When only the momentum inputs are given,
the energy method is fed the momentum result: its energy loss, theta_e = PDOF_x + 90° and its
separation velocity (§5), and the two columns agree to round-off, sliding and restitution
included. A sideswipe case (`separation_vx`, `separation_vy`) is solved as sliding.

Per vehicle it prints the crush energy, the stiffness used, crush width and maximum crush, the
force angle to the face, moment arm h, γ, equivalent mass, BES, ΔV (magnitude, longitudinal,
lateral), PDOF in degrees clockwise and as a clock direction, the crush centroid and the
contact point (a point given in the case wins over the centroid; both are shown), M_eff and
the separation velocity; `--json` carries the same. Notes say in words what a flagged status
means. The `diff %` column is the relative difference of the two methods' values in percent:
|momentum − energy| over the larger of the two (angles wrapped to ±180° first; a value near
zero, as a separating speed of 10⁻¹⁶, against 1 % of the largest value of its kind). `--out`
writes the scene (n–t axes, impulse line, labelled velocities with a scale bar, the crushed
faces), one crush-profile figure and one stiffness figure per vehicle.

**Head-on and rear-end collisions.** When the headings are nearly collinear the energy method
cannot split the closing speed into the two pre-impact speeds: an error in the closing velocity
(from E, theta_e or the geometry) is amplified in them by `speed_amplification`, about
1/|sin θ|. Beyond 5× (within 16° of head-on or rear-end) `solve` does not give the speeds: it
gives ΔV and the closing speed, which are determined, and says how far 1° of theta_e would move
the speeds. Two remedies: one known speed (`v = "…"` on one vehicle, from an event data recorder,
a witness or a stopped vehicle: the other speed then follows from the closing speed along the
force line, at any heading, §4), or a reconstruction from evidence that adds run-out and
recorder data to the crush.

```bash
crashmc solve published_4_1
crashmc solve illustrative_rear_end --units metric          # striking speed known
crashmc solve illustrative_crash3 --units metric --out figs/ --json
```""",
    "mc": """Runs a Monte Carlo study of the case's `[uncertainty]` table (see [Case files](case_files.md)).
The model is crash3 when both vehicles have crush profiles and stiffness and the case gives
`theta_e`, the energy method when it gives `theta_e` and an energy, and the momentum method
otherwise. `--samples` (a positive whole number: `200000`, `2e5` or `2_000_000`) and `--seed` override the case's
`[mc]` table (defaults 100 000 samples, seed 0); `--threads` above the machine's cores is
warned about (the extra threads only take turns and slow the run). A study estimated to take
over a minute says how long (from a short pilot) and asks; `--yes` runs it without asking. The status line counts
every flag; ill-conditioned samples enter the ΔV statistics but not the speeds'. With `--out`
it writes `summary.json` (the marker of a complete report, written last), `summary.csv` and the
histograms; a folder that already holds a report is refused unless `--force`. `--checkpoint
FILE` resumes from the file if it exists and updates it after every call of the engine; Ctrl-C
stops the run, keeps the partial result and exits 130. A study in which no sample gives a
valid result exits 4, says which statuses the samples had and what the most frequent means,
and writes no report.

```bash
crashmc mc my_case.toml --samples 1e6 --seed 1 --progress --checkpoint run.ckpt --out report/
crashmc mc my_case.toml --scheduler tcp://scheduler:8786
```""",
    "sweep": """Prints ΔV, the recovered speeds, the closing speeds and the speed amplification as `theta_e`
goes from 0 to 360° (§9), or, with `--over theta`, as the approach angle theta does with
theta_e fixed, at `--points` evenly spaced angles (default 361; a whole number from 2 to
1,000,000, written as `--samples` takes it: `721`, `1e4`, `10_000`). Crush cases are solved
with crash3 at every angle, since the crush energy depends on it; a momentum case uses its energy
loss. `--out` writes the figure: the band where both speeds are physical shaded, the
ill-conditioned band hatched, the poles of the tan² α correction clipped and marked, and a
panel of post-impact headings.

```bash
crashmc sweep published_4_3 --out figs/
crashmc sweep illustrative_crash3 --over theta --out figs/
```""",
    "find-pdof": """Finds every physical force direction `theta_e` consistent with one scene observation (§9):
the speed ratio |v2|/|v1| (`--speed-ratio`), a vehicle's post-impact direction of travel
(`--heading-after1`, `--heading-after2`), or the heading of the closing or separation velocity
(`--closing-heading`, `--separation-heading`), in degrees CCW from vehicle 1's heading. Give
exactly one. Each root is printed as theta_e, clockwise PDOF and clock direction, with the
speeds and ΔV there; when no direction satisfies the evidence it exits 4. A heading must be
finite and one beyond a turn (±360°) is warned about (`--heading-after1 = 3500 deg is outside
one turn …`); `--speed-ratio` must be finite and above 0 (a vehicle at rest is a known speed:
give it in the case and run `solve`), and one above 20 is warned about.

```bash
crashmc find-pdof published_4_3 --speed-ratio 2
crashmc find-pdof published_4_3 --heading-after1 -30
```""",
    "nhtsa": """Reads an NHTSA crash-test file (its zip, folder or `.EV5` file) and reports the test's
summary, the measured ΔV of each vehicle with its spread over sensors, restitution, the barrier
force, crush and energy, and the stiffness coefficients by every method of [§12](model.md).
`--out` writes the figures (filtered pulses, barrier force against time and against dynamic
crush with the fitted lines, the crush profile), `--case OUT.toml` a case file of the test
(a barrier test's vehicle 2 is `barrier = true`). Every value of that case file the test does
not measure (k, the overhangs, the order and placing of the crush points, b0, theta_n,
theta_e, e of a vehicle-to-vehicle test, mu_frac) carries an inline comment saying what was
assumed and why, theta_e's also whether the CDC clocks contradict it. An existing `--case`
file is refused unless `--force`, and so is one in a folder that does not exist (it is not
created); the file is written whole or not at all.

Warnings (`crashmc: warning: …`; `--strict` refuses them): a `--sill-spacing` (metres) outside
0.5-3 m, say 750 typed for 750 mm, or wider than the vehicle; a `--b0` outside the case
files' plausible no-damage speeds; and crush depths that contradict the test's own numbers
(negative, deeper than its listed maximum crush CRHDST, a crush width wider than the vehicle),
as in test 7292, whose DPD1-6 are coordinate-machine readings of the bumper reinforcement. The
warning says what is inconsistent and what the exported case does about it (negative depths set
to 0, the rest kept as they are), and the case file carries it as a comment. Lengths in the
notes (the assumed sill spacing) are in `--units` like every other printed length.

```bash
crashmc nhtsa v10146.zip --out figs/ --case camry.toml
crashmc nhtsa v07292.zip --json --units si
```""",
    "reconstruct": """Posterior pre-impact speeds from the case's `[evidence]` (run-out to rest, event data
recorder values, crush energy): prior against posterior, the effective sample size, the log
evidence and each evidence item's check. See [Reconstruction](reconstruction.md).""",
    "figure": """Figures that need no case. `partition`: the energy partition of the non-dimensional model
(§8) for the published example: identical 3500 lb vehicles, k = h = 4 ft, E_R = 10,000 lbf·ft,
σ1 from −2 to 1, each branch's energy in units of the dissipated energy.

```bash
crashmc figure partition --out figs/
```""",
    "cases": """Lists the shipped case files by name and title (`--json`: `{"cases": [{"name", "title"}, …],
"warnings": […]}`). Any command that takes a case accepts these names as well as paths.""",
}

HEAD = """# Command line

`crashmc` (also `python -m crashmc`) runs a [case file](case_files.md) without writing Python.
Every subcommand that takes a `case` accepts a path to a TOML file or the name of a shipped
case (`crashmc cases`).

```bash
crashmc solve published_4_1      # momentum, then the energy method fed its result (§5)
crashmc mc my_case.toml --samples 1e6 --seed 1 --out report/
crashmc sweep published_4_3      # every output as theta_e goes 0-360 deg (§9)
crashmc find-pdof published_4_3 --speed-ratio 2
```

**Common options.** `--units us|si|metric` chooses the units of printed tables and figures
(default `us`: mph, lb, in, lbf·ft, deg; `metric`: km/h, kg, m, cm of crush, kJ, deg); `--json`
prints machine-readable output instead; `--strict` refuses implausible inputs (below). They go
before or after the subcommand.

**Plausibility warnings.** An input inside its valid range but outside the range real vehicles
and crashes take (a 1480 g vehicle, say) is computed and warned about on stderr, once per
message: `crashmc: warning: case.toml:3: vehicle1.mass = 1480 g is below …`. `--strict` refuses
it instead: `crashmc: error: … (--strict)`, exit 2. Every JSON object the command line prints
carries a `"warnings"` list of these messages (empty when there are none), as does an `mc`
report's `summary.json`. A `--threads` above the machine's cores is warned about the same way.

**Exit codes.**

| code | meaning |
|---|---|
| 0 | success (also when the reader of the output goes away, as with `| head`) |
| 2 | bad input: a case file, an option or an output folder (the message names the file, line, field and rule) |
| 3 | an internal error (a bug; please report it) |
| 4 | no result: the run finished but nothing it computed is valid (below); stderr says which status, what it means and what to check |
| 5 | a flagged reconstruction (`crashmc reconstruct`): the evidence conflicts with the model or the prior, or the sampler did not reach a sound posterior; the report says which item pulls |
| 130 | interrupted (Ctrl-C); a Monte Carlo run keeps its partial result and checkpoint |

**No result is not a success.** `solve` exits 4 when no method gives numbers, e.g. when the
force on a crushed face comes from inside the vehicle (`force_from_inside`: the crush profile
is on the wrong face or theta_e is wrong) or the contact points separate (`separating_contact`:
no impact with these speeds, theta and theta_n); it prints the status and the reason instead
of a table of undefined numbers. `mc` exits 4 when no sample is valid (and writes no report),
`sweep` when no angle is, `find-pdof` when no force direction satisfies the evidence. A partial
result (one method gives numbers, the other none) exits 0 and says which column has no result
and why; `--json` outputs carry the reasons in `"no_result"`.

**Reports are never half-written or silently replaced.** Each file is written to a temporary
file and renamed; `summary.json` comes last; a folder that already holds a report or figure is
refused unless `--force`.
"""


def help_text(*args: str) -> str:
    from crashmc.cli import main

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        main([*args, "--help"])
    return buf.getvalue().rstrip()


def page() -> str:
    os.environ["COLUMNS"] = "100"  # argparse wraps help at the terminal width
    top = help_text()
    names = re.search(r"positional arguments:\s*\{([a-z,-]+)\}", top).group(1).split(",")
    out = [HEAD, "\n## `crashmc`\n\n```text\n" + top + "\n```\n"]
    for n in names:
        out.append(f"\n## `crashmc {n}`\n\n{PROSE.get(n, '')}\n\n```text\n{help_text(n)}\n```\n")
    return "".join(out)


if __name__ == "__main__":
    PAGE.write_text(page())
    sys.exit(0)
