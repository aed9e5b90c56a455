"""The README and the docs/ pages tell the truth: their code runs, their numbers are what the engine
computes, their links resolve, and the README's test command is the one CI runs."""
import re
from pathlib import Path

import pytest

import slosh_pin as sp
from slosh_pin import paper, stacks
from slosh_pin.flatley import flatley_damping, flatley_tau_min
from slosh_pin.sweep import minimum, sweep
from slosh_pin.tank import fill_fraction, slug_inertia
from slosh_pin.units import rpm_to_rad_s

ROOT = Path(__file__).resolve().parent.parent
README = (ROOT / "README.md").read_text()
DOCS = {p.relative_to(ROOT).as_posix(): p.read_text() for p in sorted((ROOT / "docs").glob("*.md"))}
PAGES = {"README.md": README, **DOCS}


def python_blocks():
    return [pytest.param(name, i, block, id=f"{name}-{i}") for name, text in PAGES.items()
            for i, block in enumerate(re.findall(r"```python\n(.*?)```", text, re.S))]


@pytest.mark.parametrize("name,i,block", python_blocks())
def test_python_blocks_run(name, i, block, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    exec(compile(block, f"{name} block {i}", "exec"), {})


def test_docs_exist_and_links_resolve():
    """The README is short and points at docs/ pages that exist; every relative link resolves."""
    assert len(README.encode()) <= 12_000
    assert len(DOCS) >= 3
    for name, text in PAGES.items():
        base = (ROOT / name).parent
        for target in re.findall(r"\]\(([^)#\s]+\.md)(?:#[^)]*)?\)", text):
            if "://" not in target:
                assert (base / target).is_file(), f"{name}: link to {target}"


def test_readme_test_command_is_what_ci_runs():
    cmds = re.findall(r"```bash\n(.*?)```", README, re.S)
    test_cmd = [c.strip() for c in cmds if "pytest" in c][0]
    assert test_cmd in (ROOT / ".ci" / "run").read_text()


def test_readme_paper_table(bundled_time_constants):
    """Rebuild the README's summary table from the engine and compare it character for character."""
    slug = sp.load("triana_slug")
    ax = sp.stack_axes(slug)
    i_ss = slug_inertia(stacks.TRIANA_PROPELLANT, stacks.TRIANA_TANK_RADIUS)
    res = {"fill": fill_fraction(145.0, 1000.0, stacks.TRIANA_TANK_RADIUS), "table1": [], "table2": []}
    for rpm in (52, 60, 68):
        w = rpm_to_rad_s(rpm)
        res["table1"].append({"rpm": rpm, "c_F": flatley_damping(i_ss, ax.i_spin, ax.i_transverse[0], w),
                              "tau_min": flatley_tau_min(i_ss, ax.i_spin, ax.i_transverse[0], w)})
    for name in paper.PAPER["table2"]:
        res["table2"].append({"model": name, "tau_linear": bundled_time_constants[name]["linear"].tau_s})
    for key, name in (("slug_60", "triana_slug"), ("pendulum_60", "triana_pendulum")):
        res[key] = {m: r.tau_s for m, r in bundled_time_constants[name].items()}
    rows = sweep(sp.load("triana_pendulum"), {"tank_pivot.damping": "0.5:100:200:log"}, workers=1)
    res["fig5"] = {"min_tau": minimum(rows)["tau_s"]}
    block = README.split("<!-- paper-table -->\n")[1].split("<!-- /paper-table -->")[0].strip()
    assert block == paper.summary_table(paper.table_rows(res))


def test_readme_sensitivity_table(tmp_path):
    table = DOCS["docs/validation.md"].split("## Sensitivity")[1].split("\n\n`slosh_pin.stacks")[0]
    rows = [r for r in table.splitlines() if r.startswith("| ") and not r.startswith("| variant")]
    share = stacks.TRIANA_IO / stacks.TRIANA_PROPELLANT * stacks.TRIANA_M2
    variants = [{}, {"pendulum_transverse": share}, {"pendulum_transverse": share / 2},
                {"pivot_above": True}, {"pendulum_spin": 1e-9}, {"pendulum_spin": stacks.TRIANA_IO}]
    assert len(rows) == len(variants)
    for row, kw in zip(rows, variants):
        nominal, worst = (float(x) for x in row.strip("| ").split(" | ")[1:])
        path = tmp_path / "variant.urdf"
        path.write_text(stacks.triana_pendulum(**kw))
        sm = sp.load(path)
        assert round(sp.time_constant(sm, 60).tau_s, 1) == nominal
        assert round(minimum(sweep(sm, {"tank_pivot.damping": "0.5:100:120:log"}, workers=1))["tau_s"], 1) == worst
